"""Package tests under src/*/test reuse the fixtures of tests/conftest.py."""

pytest_plugins = ["tests.conftest"]
