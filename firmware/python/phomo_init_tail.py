
# -- appended by phomo's build (firmware/python/phomo_init_tail.py), not by lcm-gen --
# The numerical core (the module phomo_core: moments, features and their L, the alignment,
# one servo step) under this package's name as well: `import phomo; phomo.moments(...)`
# beside the message types (`phomo.twist_t`). Looked up on first use, so that the message
# types import where the compiled core is not built; a name in neither is an AttributeError
# that says which.
def __getattr__(name):
    import importlib

    if name.startswith("__"):
        raise AttributeError(f"module 'phomo' has no attribute {name!r}")
    try:
        core = importlib.import_module("phomo_core")
    except ImportError as e:
        raise AttributeError(
            f"module 'phomo' has no attribute {name!r}: it is not a message type, and the core "
            f"(phomo_core, built by `make build`) does not import: {e}") from e
    try:
        return getattr(core, name)
    except AttributeError:
        raise AttributeError(f"module 'phomo' has no attribute {name!r} (neither a message type nor in phomo_core)") from None


def __dir__():
    names = set(globals())
    try:
        import phomo_core

        names.update(n for n in dir(phomo_core) if not n.startswith("_"))
    except ImportError:
        pass
    return sorted(names)
