"""Supplies: what feeds the valves' P ports."""
