"""Webots' e-puck controller API, emulated on the continuous body (docs/webots.md).

A controller script written for Webots' e-puck runs unchanged on every robot of a swarm:
``epuck-swarm run --webots SCRIPT.py``. The ``webots`` controller
(:mod:`epuck_swarm.controllers.webots`) runs it; this package is the emulation:
:mod:`.controller` is the ``controller`` module the script imports, :mod:`.devices` the
e-puck's devices, :mod:`.runtime` the scripts' greenlets, :mod:`.render` the camera.
"""
