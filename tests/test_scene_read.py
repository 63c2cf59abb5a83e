"""Reading a scene file: the bytes, their text, and the errors naming the file (shared by
``load_scene`` and the episode's memoised ``read_true_scene``)."""

from __future__ import annotations

import hashlib
import json

import pytest

from epog_cli.bench.episode import read_true_scene
from epog_cli.errors import SceneFormatError
from epog_cli.scene.io import decode_scene, dumps_scene, load_scene, read_scene_bytes, save_scene
from epog_cli.scene.model import Node, Scene


def _scene(sid: str) -> Scene:
    s = Scene.empty(sid)
    s.add(Node("room|1", "Kitchen", "room", 1, polygon=((0, 0), (4, 0), (4, 4), (0, 4))))
    return s


def test_an_unreadable_file_is_named(tmp_path):
    missing = tmp_path / "missing.json"
    with pytest.raises(SceneFormatError) as e:
        read_scene_bytes(missing)
    assert e.value.file == str(missing) and "cannot read" in str(e.value) and "No such file" in str(e.value)
    with pytest.raises(SceneFormatError, match="cannot read.*Is a directory"):
        read_scene_bytes(tmp_path)
    (tmp_path / "s.json").write_bytes(b"\x00\xff{}")
    assert read_scene_bytes(tmp_path / "s.json") == b"\x00\xff{}"


def test_bytes_that_are_not_utf8_are_named_with_the_codecs_reason():
    with pytest.raises(SceneFormatError) as e:
        decode_scene(b'{"id": \xff}', "houses/h.json")
    assert e.value.file == "houses/h.json"
    assert "cannot read: 'utf-8' codec can't decode byte 0xff in position 7: invalid start byte" in str(e.value)
    assert decode_scene("{\"id\": \"Küche\"}\r\n\r".encode(), "f") == "{\"id\": \"Küche\"}\n\n"  # as text mode reads


@pytest.mark.parametrize("eol", ["\n", "\r\n", "\r"])
def test_load_scene_reports_json_errors_at_the_line_a_text_read_sees(tmp_path, eol):
    p = tmp_path / "bad.json"
    p.write_bytes(eol.join(['{"format": "epog-scene/1",', '"id": "x",', '"nodes": [,]}']).encode())
    with open(p, encoding="utf-8") as f:  # Python's text mode, not the code under test
        with pytest.raises(json.JSONDecodeError) as want:
            json.loads(f.read())
    assert want.value.lineno == 3
    with pytest.raises(SceneFormatError, match=f"not valid JSON: {want.value.msg} at line 3") as got:
        load_scene(p)
    with pytest.raises(SceneFormatError) as episode:  # the episode's own read says the same
        read_true_scene(str(p))
    assert str(episode.value) == str(got.value)


def test_read_true_scene_memo_follows_the_bytes(tmp_path, monkeypatch):
    import epog_cli.scene.io as io

    parsed = []
    monkeypatch.setattr(io, "loads_scene_bytes", lambda data, file: parsed.append(file) or io.loads_scene(
        io.decode_scene(data, file), file))
    p = save_scene(_scene("test/one"), tmp_path / "s.json")
    first, digest = read_true_scene(str(p))
    assert digest == hashlib.sha256(p.read_bytes()).hexdigest() and first.id == "test/one"
    again, same = read_true_scene(str(p))
    assert same == digest and again is not first and dumps_scene(again) == dumps_scene(first)
    assert parsed == [str(p)]  # the second read came from the memo
    p.write_text(dumps_scene(_scene("test/two")), encoding="utf-8")
    changed, other = read_true_scene(str(p))
    assert other != digest and changed.id == "test/two" and parsed == [str(p)] * 2
    p.write_bytes(b'{"id": \xff}')
    with pytest.raises(SceneFormatError) as e:
        read_true_scene(str(p))
    with pytest.raises(SceneFormatError) as want:
        load_scene(p)
    assert str(e.value) == str(want.value) and "cannot read: 'utf-8' codec" in str(e.value)
