"""Property test: any input to the clip model is either accepted or rejected with ClipError."""

import numpy as np
import pytest
from dataset_helpers import box_points, hand_trajectory, object_trajectory
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from lerobot_hop.datasets import ClipError, ClipSource, HandObjectClip

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
WEIRD = st.one_of(
    st.none(),
    st.text(max_size=5),
    st.lists(st.lists(st.floats(), max_size=3), max_size=4),  # ragged nested lists
    hnp.arrays(
        dtype=st.sampled_from([np.float64, np.int32, np.bool_, np.complex64]),
        shape=hnp.array_shapes(max_dims=3),
    ),
)


@st.composite
def maybe_broken_clip(draw):
    """A valid clip with a few of its fields replaced by malformed or extreme values."""
    t = draw(st.integers(2, 40))
    good = {
        "keypoints": hand_trajectory(t),
        "timestamps": np.arange(t) / 30.0,
        "object_points": box_points(50),
        "object_pose": object_trajectory(t),
        "side": "right",
    }
    breakers = {
        "keypoints": st.one_of(
            WEIRD,
            hnp.arrays(
                np.float64,
                st.sampled_from([(t, 21, 3), (t, 21), (t + 1, 21, 3), (t, 20, 3)]),
                elements=FLOATS,
            ),
            st.just(hand_trajectory(t) * 1000.0),
        ),
        "timestamps": st.one_of(
            WEIRD, hnp.arrays(np.float64, st.sampled_from([(t,), (t, 1)]), elements=FLOATS)
        ),
        "object_points": st.one_of(
            WEIRD, hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=6), elements=FLOATS)
        ),
        "object_pose": st.one_of(
            WEIRD, hnp.arrays(np.float64, st.sampled_from([(t, 4, 4), (t, 3, 4)]), elements=FLOATS)
        ),
        "side": st.one_of(st.sampled_from(["right", "left", "RIGHT", ""]), st.integers()),
        "hand_observed": st.one_of(WEIRD, hnp.arrays(np.bool_, st.sampled_from([(t,), (t + 1,)]))),
        "object_observed": st.one_of(WEIRD, hnp.arrays(np.bool_, st.sampled_from([(t,), (t, 1)]))),
    }
    for key in draw(st.sets(st.sampled_from(sorted(breakers)), max_size=3)):
        good[key] = draw(breakers[key])
    return good


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fields=maybe_broken_clip(), mirror=st.booleans())
def test_every_input_is_accepted_or_rejected_with_clip_error(fields, mirror):
    try:
        clip = HandObjectClip(**fields, source=ClipSource("fuzz", "case"))
        out = clip.prepare(mirror_left=mirror)
    except ClipError as error:
        assert error.clip_id == "fuzz/case" and error.message
        return
    assert out.side == "right" and out.num_frames >= 16
    assert out.hand_observed.shape == out.object_observed.shape == (out.num_frames,)
    assert all(gap.seconds <= 0.25 + 2 / 20 + 1e-9 for gap in out.gaps())  # judged before resampling
    assert np.all(np.isfinite(out.keypoints)) and np.all(np.diff(out.timestamps) > 0)


def test_gaps_that_merge_in_resampling_are_rejected():
    """Hypothesis found it: a hand seen in lone frames 0.23 s apart passes the source check, but no
    20 Hz frame lands on the lone frames at 30 Hz, so its gaps merge into one of 0.45 s."""
    t = 24
    seen = np.zeros(t, dtype=bool)
    seen[[2, 9, 16]] = True
    clip = HandObjectClip(
        keypoints=hand_trajectory(t), timestamps=np.arange(t) / 30.0, object_points=box_points(50),
        object_pose=object_trajectory(t), side="right", hand_observed=seen, source=ClipSource("fuzz", "lone"),
    )  # fmt: skip
    assert all(gap.seconds <= 0.25 for gap in clip.gaps())
    with pytest.raises(ClipError, match=r"hand unobserved for 0\.45 s"):
        clip.prepare()
