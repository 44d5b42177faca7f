"""The controller: VDC as pure math (``vdc``), the Drake controller systems and the
reference path. Imports ``model`` and ``config``.
"""
