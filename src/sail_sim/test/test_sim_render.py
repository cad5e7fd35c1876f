"""Rendering: a PNG of the scene from the function and from the CLI."""

import matplotlib.image as mpimg
import numpy as np
from sail_sim.core import World
from sail_sim.render import Tracks, main, render_scene

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_render_scene_writes_a_png_that_shows_the_current_target(tmp_path):
    world = World()
    tracks = Tracks(world.n_boats)
    for _ in range(40):
        world.step(np.zeros(3))
        tracks.add(world.observe().pose)
    east = render_scene(world, tmp_path / "east.png", tracks)
    assert east.read_bytes()[:8] == PNG_MAGIC
    image = mpimg.imread(east)
    assert image.shape[0] > 300 and image.shape[1] > 800
    for b in range(world.n_boats):  # every boat sails into the east target: west becomes current
        world.place_boat(b, 70.0, 0.0, -1.5)  # heading south: no stall to outrank the entry
    world.step(np.zeros(3))
    assert world.target_index.tolist() == [1, 1, 1]
    west = render_scene(world, tmp_path / "west.png", tracks)
    assert not np.array_equal(mpimg.imread(west), image)


def test_cli_sails_and_draws(tmp_path, capsys):
    out = tmp_path / "scene.png"
    assert main(["--out", str(out), "--frames", "30", "--seed", "1"]) == 0
    assert out.read_bytes()[:8] == PNG_MAGIC and str(out) in capsys.readouterr().out
