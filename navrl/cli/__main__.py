"""``python -m navrl.cli``: the same entry point as the ``navrl`` command."""

from navrl.cli import main

if __name__ == "__main__":  # importing the module (pkgutil.walk_packages) must not run it
    main()
