"""Matplotlib figures for the command line: a simulation's (simulation), an assessment's flagged
wheels (assessment). May import the simulator and the detector, nothing else of the service.
"""
