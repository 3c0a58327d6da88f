"""crackbake's built-in presets: one TOML file per preset and the images they use.

This package holds only data (installed with crackbake, found with
``importlib.resources``); load them with :func:`baker.app.presets.load_preset` or
``crackbake presets``.  A preset file of your own works anywhere, by its path.
"""
