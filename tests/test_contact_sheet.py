"""Contact rows are shrunk by a filtered resize to the exact scale, and the sheet stacks rows."""

import numpy as np
import pytest

from celtex.nodes.contact_sheet import scaled, stack_rows


@pytest.mark.parametrize("scale", [0.4, 0.25, 0.7])
def test_a_row_shrinks_to_exactly_its_scale(scale):
    row = np.zeros((320, 1932, 3), np.float32)
    assert scaled(row, scale).shape == (round(320 * scale), round(1932 * scale), 3)  # [::2] gave 0.5 for 0.4


def test_a_shrink_averages_fine_detail_instead_of_aliasing_it():
    stripes = np.zeros((60, 200, 3), np.float32)
    stripes[:, ::2] = 1.0  # one-pixel stripes: every other column white
    small = scaled(stripes, 0.4)
    assert abs(small.mean() - 0.5) < 0.01  # measured 0.5000
    assert np.abs(small - 0.5).max() < 0.12  # measured 0.092; taking every 2nd column gives all 1.0


def test_a_flat_image_stays_flat_and_scale_one_is_the_identity():
    grey = np.full((50, 80, 4), 0.3, np.float32)
    assert np.abs(scaled(grey, 0.5) - 0.3).max() < 1e-5  # measured 2e-7
    assert scaled(grey, 1.0) is grey


def test_rows_stack_top_to_bottom_padded_with_white():
    wide, narrow = np.zeros((2, 5, 3)), np.full((3, 4, 4), 0.5)
    sheet = stack_rows([wide, narrow])
    assert sheet.shape == (5, 5, 4)
    assert (sheet[:2, :, :3] == 0).all() and (sheet[:2, :, 3] == 1).all()  # the wide row, given an opaque alpha
    assert (sheet[2:, :4] == 0.5).all() and (sheet[2:, 4] == 1).all()  # the narrow one, padded white on the right
