"""The output messages, decoded by an independent CDR implementation (rosbags) and checked
field by field against the frame columns they come from (models/frame.py)."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from powertrain_sim.models import frame as F
from powertrain_sim.outputs import JOINTS, OUTPUT_TOPICS, encode_outputs


@pytest.mark.parametrize("m", [1, 7])
def test_fields_match_the_frames(params, m: int) -> None:
    ts = get_typestore(Stores.ROS2_JAZZY)
    rng = np.random.default_rng(m)
    fr = rng.normal(size=(m, F.NCOL))
    fr[:, F.T] = 3.25 + np.arange(m) * 1e-3
    pp, r23, r34 = rng.random(m), rng.random(m) * 100, rng.random(m) * 100
    offset = 1_767_225_600 * 10**9
    stamps = offset + np.rint(fr[:, F.T] * 1e9).astype(np.int64) + 7
    msgs = encode_outputs(fr, pp, r23, r34, params, stamps)
    assert set(msgs.rows) == {name for name, _ in OUTPUT_TOPICS}
    np.testing.assert_array_equal(msgs.stamps_ns, stamps)
    dec = {name: [ts.deserialize_cdr(raw, typ) for raw in msgs.messages(name)]
           for name, typ in OUTPUT_TOPICS}
    for i in range(m):
        row = fr[i]
        th1 = row[F.THETA0] - row[F.THETA01]
        th2 = th1 - row[F.THETA12]
        th3 = (row[F.DELTA23] - params.r_hi * th2) / params.r_ho
        th4 = (row[F.DELTA34] - params.r_ui * th3) / params.r_uo
        js = dec["driveline/joint_states"][i]
        assert list(js.name) == list(JOINTS) and js.effort.size == 0
        assert (js.header.stamp.sec * 10**9 + js.header.stamp.nanosec) == msgs.stamps_ns[i]
        np.testing.assert_allclose(js.position, [row[F.THETA0], th1, th2, th3, th4], rtol=1e-15)
        np.testing.assert_array_equal(js.velocity, row[[F.OMEGA0, F.OMEGA1, F.OMEGA2, F.OMEGA3,
                                                        F.OMEGA4]])
        cl = dec["driveline/clutch"][i]
        assert list(cl.name) == ["clutch_damper"]
        assert (cl.position[0], cl.velocity[0], cl.effort[0]) == (
            row[F.THETA01], row[F.OMEGA0] - row[F.OMEGA1], row[F.T01])
        gm = dec["driveline/gear_mesh"][i]
        assert list(gm.name) == ["headset_mesh", "unloaded_mesh"]
        np.testing.assert_array_equal(gm.position, row[[F.DELTA23, F.DELTA34]])
        np.testing.assert_allclose(gm.velocity, [params.r_hi * row[F.OMEGA2] + params.r_ho * row[F.OMEGA3],
                                                 params.r_ui * row[F.OMEGA3] + params.r_uo * row[F.OMEGA4]],
                                   rtol=1e-15)
        np.testing.assert_array_equal(gm.effort, row[[F.F23, F.F34]])
        assert [dec[f"driveline/metrics/{k}"][i].data for k in ("theta01_dot_pp", "rattle_23",
                                                                "rattle_34")] == [pp[i], r23[i], r34[i]]
