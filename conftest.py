"""Package tests under src/*/test reuse the fixtures of tests/conftest.py."""

from tests.conftest import *  # noqa: F403 - the fixtures, by name
