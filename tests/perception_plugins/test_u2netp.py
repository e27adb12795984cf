"""u2netp: masks on real photos, the target-only default, input sizes per crop."""

import numpy as np
import pytest
from skimage import data

from vlaskills.config import load_config
from vlaskills.perception.masks import box_masks
from vlaskills.runtime import Perception
from vlaskills.skills.find_object import FindResult, find_object
from vlaskills.types import Frame

pytestmark = pytest.mark.model


@pytest.fixture(scope="module")
def two_cups() -> Frame:
    """The coffee photo beside its mirror image: two cups, so find_object has a candidate."""
    cup = data.coffee()
    return Frame(rgb=np.ascontiguousarray(np.hstack([cup, cup[:, ::-1]])))


@pytest.mark.parametrize(
    ("candidates", "sources"), [("target", ["u2netp", "box"]), ("all", ["u2netp", "u2netp"])]
)
def test_candidates_other_than_the_target_are_segmented_only_when_asked(
    model_store, two_cups, candidates, sources
):
    config = load_config(overrides=[f"segmentation.candidates={candidates}"])
    result = find_object(Perception(config, models=model_store), two_cups, "cup")
    assert isinstance(result, FindResult), result
    assert [c.mask_source for c in result.candidates] == sources
    target, other = result.candidates
    box = box_masks(np.array([other.bbox], np.float32), two_cups.height, two_cups.width)[0]
    # a box mask is the whole box; u2netp's cup leaves the saucer and table out
    assert (other.mask_area == np.count_nonzero(box)) == (candidates == "target")
    assert 0.3 * np.count_nonzero(box) < target.mask_area < 0.95 * np.count_nonzero(box)
