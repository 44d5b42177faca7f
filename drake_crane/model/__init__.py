"""The physical model: scalar functions, geometry, friction, hydraulics, cylinders, plant.

Every law is written once over float, complex and symbolic scalars (``scalar``).
Imports only ``drake_crane.config``.
"""
