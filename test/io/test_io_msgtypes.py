"""Finding the dmv_sched_interfaces .msg files and registering them with rosbags."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from dmv_sched.io import msgtypes
from dmv_sched.io.errors import BagError
from dmv_sched.io.msgtypes import MSG_DIR_ENV, interface_msg_dir, typestore

REPO_MSG = Path(__file__).resolve().parents[2] / 'msg_defs' / 'msg'


def test_source_checkout_is_found(monkeypatch):
    monkeypatch.delenv(MSG_DIR_ENV, raising=False)
    assert interface_msg_dir() == REPO_MSG
    store = typestore()
    for name in ('RelativeMeasurement', 'RelativeMeasurementArray', 'TraceMetadata', 'Belief'):
        assert f'dmv_sched_interfaces/msg/{name}' in store.fielddefs
    msg = store.types['dmv_sched_interfaces/msg/RelativeMeasurement']
    assert {'observer_id', 'target_id', 'range', 'bearing', 'covariance'} <= set(
        msg.__dataclass_fields__
    )


def test_env_var_first(monkeypatch, tmp_path):
    copy = tmp_path / 'msg'
    shutil.copytree(REPO_MSG, copy)
    monkeypatch.setenv(MSG_DIR_ENV, str(copy))
    assert interface_msg_dir() == copy
    monkeypatch.setenv(MSG_DIR_ENV, str(tmp_path / 'empty'))
    with pytest.raises(BagError, match=f'{MSG_DIR_ENV}=.* has no RelativeMeasurementArray.msg'):
        interface_msg_dir()


def test_ament_prefix_and_nothing_found(monkeypatch, tmp_path):
    monkeypatch.delenv(MSG_DIR_ENV, raising=False)
    monkeypatch.setattr(msgtypes, '_SOURCE_MSG_DIR', tmp_path / 'no_checkout')
    prefix = tmp_path / 'install'
    share = prefix / 'share' / 'dmv_sched_interfaces' / 'msg'
    shutil.copytree(REPO_MSG, share)
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{tmp_path / "other"}:{prefix}')
    assert interface_msg_dir() == share
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path / 'other'))
    with pytest.raises(BagError, match='cannot find the dmv_sched_interfaces .msg files'):
        interface_msg_dir()


@pytest.mark.parametrize(
    ('text', 'match'),
    [('float64[ x\n', 'Belief.msg.* does not parse'), ('NoSuchType x\n', 'does not resolve')],
)
def test_bad_definition(monkeypatch, tmp_path, text, match):
    copy = tmp_path / 'msg'
    shutil.copytree(REPO_MSG, copy)
    (copy / 'Belief.msg').write_text(text)
    monkeypatch.setenv(MSG_DIR_ENV, str(copy))
    with pytest.raises(BagError, match=match):
        typestore()
