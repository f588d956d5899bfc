"""The Scalewatch service: command line, settings, persistence (and, later, the REST API).

It composes the simulator and the detector and owns all input and output.
"""
