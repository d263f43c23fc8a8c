"""toonbake's command-line layer (installed as ``toonbake_cli``).

It parses options, calls the :mod:`toonbake` library and reports. The library
never imports this package.
"""
