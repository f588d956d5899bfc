"""One router per resource, included by :mod:`service.api.app`. May import the rest of service.api
(not app) and the layers below it; no router imports another.
"""
