"""Widget-free logic of the plugin: command lines, output parsing, selections, settings.

Only :mod:`.settings` touches QGIS (``QgsSettings``); the other modules are plain Python
so they can be reasoned about (and tested) without a running QGIS.
"""
