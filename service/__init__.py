"""The Scalewatch service: the command line, HTTP API, job pipeline, fleet state and storage.
May import detector and simulator; inside, cli → api → pipeline → fleet → … → store (pyproject).
"""
