import numpy as np
import pytest

from deixis.errors import InputError
from deixis.model import AngularErrorModel, load_model, preset_names
from deixis.model.presets import PRINTED, preset_row

# A few cells typed again from the paper, independently of presets.py.
PAPER_CELLS = [
    ("MS-Elbow-Hand", "T1", (-15.7, 2.9, 5.5, 6.1)),
    ("NI-Elbow-Hand", "T2", (-3.8, 6.6, 11.3, 10.9)),
    ("MS-Head-Hand", "T4", (-4.0, 1.7, -4.3, 3.2)),
    ("NI-Head-Hand", "T4", (-3.2, 2.5, 1.45, 4.8)),
    ("NI-Head-Hand", "T7", (-12.3, 5.2, -8.9, -2.5)),
    ("MS-Elbow-Hand", "ALL", (-11.3, 7.7, 8.5, 4.5)),
    ("NI-Elbow-Hand", "ALL", (-11.2, 7.6, 9.6, 6.3)),
    ("MS-Head-Hand", "ALL", (-1.1, 8.5, -10.7, 4.8)),
    ("NI-Head-Hand", "ALL", (-2.4, 9.6, -5.3, 6.4)),
]


@pytest.mark.parametrize(("method", "target", "row"), PAPER_CELLS)
def test_printed_tables(method, target, row):
    assert PRINTED[method][target] == row


def test_every_method_has_all_targets_and_4_values():
    assert len(PRINTED) == 4
    for rows in PRINTED.values():
        assert list(rows) == ["T1", "T2", "T3", "T4", "T5", "T6", "T7", "ALL"]
        assert all(len(r) == 4 for r in rows.values())


def test_negative_sigmas_are_used_as_absolute_values_and_noted():
    negatives = [(m, t) for m, rows in PRINTED.items() for t, r in rows.items() if r[1] < 0 or r[3] < 0]
    assert sorted(negatives) == [("MS-Head-Hand", "T7"), ("NI-Elbow-Hand", "T7"), ("NI-Head-Hand", "T7")]
    _, _, row, notes = preset_row("NI-Elbow-Hand/T7")
    assert row[3] == 3.0 and len(notes) == 1 and "-3.0" in notes[0]
    model = AngularErrorModel.from_preset("NI-Elbow-Hand/T7")
    assert model.notes_ and np.all(model.std_ > 0)


def test_preset_model_values_and_ray():
    m = AngularErrorModel.from_preset("ni-head-hand/t2")
    assert m.rays == ("head-hand",)
    assert np.allclose(np.rad2deg(m.mean_), [10.2, -5.7])
    assert np.allclose(np.rad2deg(m.std_), [6.7, 8.0])
    assert np.allclose(m.covariance_, np.diag(m.std_**2))


def test_preset_names_and_lookup():
    names = preset_names()
    assert len(names) == 32 and "NI-Elbow-Hand/T2" in names
    assert isinstance(load_model("MS-Elbow-Hand/3"), AngularErrorModel)
    with pytest.raises(InputError, match="unknown preset"):
        preset_row("XX-Elbow-Hand")
    with pytest.raises(InputError, match="unknown model"):
        load_model("no-such-thing")
