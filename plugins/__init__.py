"""Bundled keypose-flow stages, installed under the import name ``keypose_flow_plugins``.

One module per implementation, grouped by kind (``plugins/<kind>/<name>.py``). The engine discovers
them through the ``keypose_flow.stages`` entry point; nothing here is imported by name by the engine.
"""
