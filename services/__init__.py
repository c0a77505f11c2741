"""nearlimits services: the work the product does, shared by the API, the command line and the viewer.

No FastAPI and no viser here: the front ends in ``nearlimits.server`` and ``nearlimits.web`` adapt
these to HTTP, the terminal and the browser (see docs/architecture.md).
"""
