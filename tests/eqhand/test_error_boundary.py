"""The error boundary (eqhand.errors.report_error): user errors exit 2 with one line, bugs exit 1."""

import errno

from eqhand.errors import UsageError, report_error


def _raised(exc, cause=None):
    try:
        try:
            if cause is not None:
                raise cause
        finally:
            raise exc
    except Exception as caught:  # noqa: BLE001 - the exception as a boundary receives it
        return caught


def test_a_full_disk_is_the_users_also_from_torchs_writer(capsys):
    torch_error = _raised(RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 952512 vs 952416"),
                          OSError(errno.ENOSPC, "No space left on device"))
    assert report_error("eqhand", torch_error, debug=False) == 2
    err = capsys.readouterr().err
    assert err.startswith("eqhand: error: no space left on ") and err.count("\n") == 1
    assert report_error("eqhand", OSError(errno.EROFS, "Read-only file system"), debug=False) == 2
    assert "read-only file system" in capsys.readouterr().err
    assert report_error("eqhand", OSError(errno.EDQUOT, "Disk quota exceeded"), debug=False) == 2
    assert "disk quota exceeded on" in capsys.readouterr().err


def test_user_errors_and_bugs(capsys):
    assert report_error("eqhand", UsageError("--x 3: out of range"), debug=False) == 2
    assert capsys.readouterr().err == "eqhand: error: --x 3: out of range\n"
    assert report_error("eqhand", RuntimeError("[enforce fail at inline_container.cc:1] other"), debug=False) == 1
    assert "internal error" in capsys.readouterr().err  # not every torch writer error is a full disk


def test_values_a_user_chooses_are_usage_errors_and_shapes_between_functions_stay_bugs():
    """eqhand.errors' rule (which is which): a chosen value -> an EqhandError (exit 2); a tensor of the
    wrong shape handed between eqhand's own functions -> a bare ValueError (a bug, exit 1)."""
    import pytest
    import torch

    from eqhand.data.errors import DataError
    from eqhand.data.resize import resize_images
    from eqhand.data.synthetic import SynthConfig
    from eqhand.errors import EqhandError
    from eqhand.hand.joints import JointRegressor
    from eqhand.hand.pose import HandPose
    from eqhand.hand.skeleton import finger_chain, joint_index
    from eqhand.hand.template import template
    from eqhand.inference import predict_hand
    from eqhand.render.camera import PinholeCamera

    chosen = [lambda: SynthConfig(size=4), lambda: HandPose.named("jazz hands"), lambda: finger_chain("sixth"),
              lambda: joint_index("elbow"), lambda: PinholeCamera(1, 10.0), lambda: PinholeCamera.from_fov(64, 179),
              lambda: template(955),
              lambda: JointRegressor(torch.full((21, 4), 0.25).numpy(), "mesh-A").check(topology_hash="mesh-B")]
    for make in chosen:
        with pytest.raises(UsageError):
            make()
    with pytest.raises(DataError, match="empty"):
        from eqhand.evaluate import predict
        predict(torch.nn.Identity(), [])
    bugs = [lambda: resize_images(torch.rand(1, 3, 8, 6), 4),
            lambda: predict_hand(torch.nn.Identity(), torch.rand(3, 3, 4, 4), [True, False])]
    for make in bugs:
        with pytest.raises(ValueError) as info:
            make()
        assert not isinstance(info.value, EqhandError), info.value  # a programming error is not the user's
    assert report_error("eqhand", _raised(UsageError("x")), debug=False) == 2
