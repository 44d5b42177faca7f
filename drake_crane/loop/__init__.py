"""The closed loop: ``build_diagram`` wires plant, hydraulics, supply, controller and
reference; ``simulate`` runs it into ``Results``; metrics and energy books of a run.
"""
