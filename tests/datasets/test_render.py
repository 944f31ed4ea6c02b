"""The clip picture command writes a PNG from generated or saved clips."""

import numpy as np
from matplotlib import image

from lerobot_hop.datasets.render import main
from lerobot_hop.datasets.synthetic import generate_clip


def test_render_saved_clips_to_png(tmp_path):
    paths = [generate_clip(0, i).save(tmp_path / f"clip{i}.npz") for i in range(2)]
    out = tmp_path / "look.png"
    main([f"--clips=[{','.join(map(str, paths))}]", f"--output={out}"])
    picture = image.imread(out)
    assert picture.shape[0] > 200 and picture.shape[1] > 400
    assert np.ptp(picture[..., :3]) > 0.5  # something was drawn, not a blank canvas
