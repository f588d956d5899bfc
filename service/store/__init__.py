"""Persistence: the database engine (db), the tables (models), the migrations runner (migrate), the
raw recordings on disk (storage). May import the detector's field list, nothing else of the service.
"""
