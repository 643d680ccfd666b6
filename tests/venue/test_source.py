"""One loader for what a tracker runs on: a venue file or a model file, typed by its format."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.fusion.venue_ekf import VenueEkfParams
from pocketnav.model import PositioningModel, save_model
from pocketnav.rss import PathLossModel
from pocketnav.rss.models import RssModels
from pocketnav.venue.model import Venue
from pocketnav.venue.source import load_source


def test_a_venue_and_a_model_come_back_typed_and_anything_else_is_refused(tmp_path):
    v = Venue(None, {0: 0.0, -1: 0.45}, "test", 0.45, 1.5, 0.1, [0.3], None, VenueEkfParams(),
              stair_factor=0.3)
    v.save(tmp_path / "venue.json")
    got = load_source(tmp_path / "venue.json")
    assert isinstance(got, Venue) and got.to_dict() == v.to_dict() and got.stair_factor == 0.3
    pl = PathLossModel.from_dict({"params": PathLossModel().get_params(), "p0_dbm": -40.0,
                                  "alpha": 2.5, "sigma_db": 4.0, "n": 100})
    m = PositioningModel(RssModels(pathloss={"phone": pl}), inputs=[{"path": "session"}])
    got = load_source(save_model(m, tmp_path / "model.json"))
    assert isinstance(got, PositioningModel) and got.inputs == [{"path": "session"}]
    (tmp_path / "step.json").write_text('{"format": "pocketnav-step-model"}')
    with pytest.raises(InputError, match="expected a venue file .* found format "
                                         "'pocketnav-step-model'") as e:
        load_source(tmp_path / "step.json")
    assert e.value.path == str(tmp_path / "step.json")
    (tmp_path / "bad.json").write_text('{"format":\n "pocketnav-venue",\n oops}')
    with pytest.raises(InputError, match="not valid JSON") as e:
        load_source(tmp_path / "bad.json")
    assert e.value.line == 3
    with pytest.raises(InputError, match="file not found"):
        load_source(tmp_path / "none.json")
    # a venue file without the stair factor (written before it existed) reads as 1: no change
    d = v.to_dict()
    del d["pdr"]["stair_factor"]
    assert np.isclose(Venue.from_dict(d).stair_factor, 1.0)
