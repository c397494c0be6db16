"""The add-on layer inside Blender: settings, panels, operators, draw handler, app handlers.

Imported only from register() (and by tests), never by the command line or the numpy core.
"""
