"""One pipeline for every command: inputs resolved from plain values, for the CLI and the API alike.

``inputs.py`` resolves what a campaign runs (domain, conditions, spec, controller probed once);
``run_domain.py`` reads the domain a run folder or zip was trained on; ``objects.py`` gives a
Python object (an SB3 model in memory, a function) its identity.
"""
