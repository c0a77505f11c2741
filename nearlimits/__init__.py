"""nearlimits: near-limits trajectory planning (Altché, Polack & de La Fortelle, IEEE IV 2017).

The numerical core is :mod:`nearlimits.core`; the HTTP service and command line live in
:mod:`nearlimits.server`; the viser 3D views in :mod:`nearlimits.web`.
"""

__version__ = "0.1.0"
