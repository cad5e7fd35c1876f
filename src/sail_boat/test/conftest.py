"""The workspace's test fixtures (sail_common.testing), by name."""

from sail_common.testing import *  # noqa: F403
