import os

import jax
import pytest

# float64 for every test, whatever the import order (jaxtrack also enables it on first use).
jax.config.update("jax_enable_x64", True)
# The command line's persistent compilation cache stays off in the tests (and in the commands
# they start): nothing is written to the user's cache directory (tests/test_cache.py turns it
# on in a temporary one).
os.environ["JAXTRACK_NO_CACHE"] = "1"


# The 60 m test track (10 m straight, 20 m cubic parabola, 30 m of R = 720 m with 90 mm cant)
# as a track file, for the command-line tests that take --track.
SHORT_TRACK_TOML = """
name = "short"
cant_base_m = 1.7196590348367657
smoothing_m = 2.0

[[segment]]
type = "straight"
length_m = 10.0

[[segment]]
type = "transition"
kind = "cubic_parabola"
length_m = 20.0

[[segment]]
type = "arc"
length_m = 30.0
radius_m = 720.0
cant_m = 0.090
direction = "left"
"""


@pytest.fixture
def short_track_file(tmp_path):
    """The 60 m test track written as ``tmp_path / "short.toml"``."""
    path = tmp_path / "short.toml"
    path.write_text(SHORT_TRACK_TOML)
    return path
