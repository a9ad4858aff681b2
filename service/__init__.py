"""The composition layer: the command line now, the HTTP service (issue 5) later.

It composes kb and perception; nothing imports it.
"""
