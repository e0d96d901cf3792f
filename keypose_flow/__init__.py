"""keypose-flow: 3-D human motion from a single camera (Fossati, Dimitrijevic, Lepetit, Fua).

Layers: ``keypose_flow.engine`` (generic workflow engine), the core modules beside it (mathematics
over numpy arrays), and the bundled stages in ``keypose_flow_plugins`` (the repository's ``plugins/``).
"""
__version__ = "0.1.0"
