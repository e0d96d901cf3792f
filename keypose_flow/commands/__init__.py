"""CLI sub-commands beyond the engine's own.

Each module here defines ``register(subparsers)`` which adds one or more sub-commands to the
``keypose-flow`` argument parser (``argparse``), setting ``func`` via ``set_defaults(func=...)``;
``func(args) -> int`` returns the exit code. ``keypose_flow.cli`` discovers these modules with
``pkgutil`` so domain commands (``synth``, ``train-motion`` ...) never edit the engine's CLI.
"""
