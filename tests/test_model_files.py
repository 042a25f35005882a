"""Model files: only files inside the domain folder or pybullet_data, hashed and copied."""
import os

import pytest

from sbaes.errors import InputError
from sbaes.io.model_files import MAX_MODEL_BYTES, copy_model, parse_urdf, resolve_model

CUBE = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def _resolve(value, domain):
    return resolve_model(value, domain, path=domain / "objects.yaml", key="objects.x.file")


def test_pybullet_urdf_brings_its_meshes(tmp_path):
    model = _resolve("pybullet_data:objects/mug.urdf", tmp_path)
    assert [f.relative for f in model.files] == ["objects/mug.urdf", "objects/mug.obj",
                                                 "objects/mug_col.obj"]
    assert parse_urdf(model).tag == "robot"
    run = tmp_path / "run"
    rel = copy_model(model, run)
    assert rel == f"models/{model.digest[:16]}/objects/mug.urdf"
    assert (run / rel).read_bytes() == model.main.source.read_bytes()
    assert (run / rel).with_name("mug_col.obj").is_file()
    assert copy_model(model, run) == rel            # a second copy changes nothing


def test_digest_follows_content(tmp_path):
    (tmp_path / "a.obj").write_text(CUBE)
    first = _resolve("a.obj", tmp_path).digest
    (tmp_path / "a.obj").write_text(CUBE + "f 1 3 2\n")
    assert _resolve("a.obj", tmp_path).digest != first


@pytest.mark.parametrize("value, message", [
    ("../x.obj", "inside"), ("/etc/passwd", "absolute"), ("http://x/y.obj", "URL"),
    ("ftp:x.obj", "URL"), ("missing.obj", "cannot read"), ("notes.txt", "URDF, OBJ or STL"),
    ("", "expected a file path")])
def test_refused_paths(tmp_path, value, message):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(InputError, match=message) as info:
        _resolve(value, tmp_path)
    assert "objects.yaml" in str(info.value) and "objects.x.file" in str(info.value)


def test_symlink_out_fifo_and_huge_file_refused(tmp_path):
    outside = tmp_path / "outside.obj"
    outside.write_text(CUBE)
    domain = tmp_path / "domain"
    domain.mkdir()
    (domain / "link.obj").symlink_to(outside)
    with pytest.raises(InputError, match="link leading outside"):
        _resolve("link.obj", domain)
    os.mkfifo(domain / "pipe.obj")
    with pytest.raises(InputError, match="not a regular file"):
        _resolve("pipe.obj", domain)
    with open(domain / "huge.obj", "wb") as fh:
        fh.truncate(MAX_MODEL_BYTES + 1)      # sparse: no 50 MB written
    with pytest.raises(InputError, match="MB"):
        _resolve("huge.obj", domain)


@pytest.mark.parametrize("text, message", [
    ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "b">]><robot>&a;</robot>', "DOCTYPE"),
    ("<robot><link><visual><geometry><mesh filename='../../etc/x.obj'/></geometry></visual>"
     "</link></robot>", "inside"),
    ("<robot><link><visual><geometry><mesh filename='package://p/x.obj'/></geometry>"
     "</visual></link></robot>", "relative to the URDF"),
    ("<robot><link>", "not well-formed"), ("<sdf/>", "not a URDF")])
def test_hostile_urdf_refused(tmp_path, text, message):
    (tmp_path / "m.urdf").write_text(text)
    with pytest.raises(InputError, match=message):
        _resolve("m.urdf", tmp_path)


def test_copy_refuses_link_leaving_the_run(tmp_path):
    (tmp_path / "a.obj").write_text(CUBE)
    model = _resolve("a.obj", tmp_path)
    run = tmp_path / "run"
    (run / "models").mkdir(parents=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (run / "models" / model.digest[:16]).symlink_to(elsewhere)
    with pytest.raises(InputError, match="outside the run"):
        copy_model(model, run)
    assert not any(elsewhere.iterdir())
