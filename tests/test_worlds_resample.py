import numpy as np

from vlmexplore.worlds.resample import resample
from vlmexplore.worlds.world import FREE, OUT_OF_BOUNDS, WALL, World


def _fine_world():
    # 4 x 3 m at 0.01 m: out of bounds ring, a 1 cm wall across x = 2 m with a 0.8 m door.
    c = np.full((300, 400), FREE, np.uint8)
    c[:20, :] = OUT_OF_BOUNDS
    c[:, 200] = WALL
    c[100:180, 200] = FREE
    lab = np.zeros(c.shape, np.int32)
    lab[:, 200:] = 2
    return World("fine", c, 0.01, (1.0, -2.0, 0.0), labels=lab, label_names={2: "kitchen"})


def test_coarser_world_keeps_size_walls_and_doors():
    fine = _fine_world()
    w = resample(fine, 0.05)
    assert w.cells.shape == (60, 80)
    assert w.size_m == fine.size_m and w.origin == fine.origin
    # the 1 cm wall still separates: every row outside the door has a wall cell near x = 3 m
    for r in list(range(5, 19)) + list(range(37, 60)):
        assert (w.cells[r, 38:42] == WALL).any()
    # the 0.8 m door stays open (at least 0.6 m of it)
    door_rows = [r for r in range(20, 37) if not (w.cells[r, 38:42] == WALL).any()]
    assert len(door_rows) * 0.05 >= 0.6
    assert (w.cells[:4, :38] == OUT_OF_BOUNDS).all() and (w.cells[5:] != OUT_OF_BOUNDS).all()
    assert w.labels is not None and w.labels[30, 70] == 2 and w.labels[30, 10] == 0


def test_coarse_worlds_are_left_alone():
    fine = _fine_world()
    assert resample(fine, 0.0) is fine
    assert resample(fine, 0.01) is fine
    coarse = resample(fine, 0.05)
    assert resample(coarse, 0.05) is coarse
