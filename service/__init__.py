"""The composition layer: the command line (`esec-lam`) and the HTTP service (FastAPI).

It composes kb and perception; nothing imports it.
"""
