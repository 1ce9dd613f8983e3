"""The shader composer: includes expanded once, defines checked both ways."""

from __future__ import annotations

import pytest

from mspp.errors import ShaderError
from mspp.gpu.shader import compose
from mspp.gpu.targets import IMAGE_LAYERS


def test_includes_and_defines_expanded():
    src = compose("eye.frag", SHADOW=2, N_LIGHT=4, COMPOSITE=0, SHADING=1, TINT=1, OCCLUDERS=1)
    assert src.startswith("#version 430 core\n")
    assert "#define N_LIGHT 4" in src and "#define SHADOW 2" in src
    assert "float sample_s(vec3 t)" in src  # from common.glsl
    assert src.count("float sample_s(vec3 t)") == 1
    assert "#include" not in src


def test_missing_define_fails_loudly():
    with pytest.raises(ShaderError, match="needs define"):
        compose("eye.frag", SHADOW=1, COMPOSITE=0, SHADING=0)


def test_unknown_define_fails_loudly():
    with pytest.raises(ShaderError, match="does not use define"):
        compose("light.frag", N_TARGETS=0, N_LIHGT=3)


def test_missing_file():
    with pytest.raises(ShaderError, match="not found"):
        compose("nope.frag")


def test_fixed_image_binding_matches_targets():
    # fused_light.frag fixes its image2DArray's unit in the source (moderngl cannot set it)
    src = compose("fused_light.frag", A_FORMAT="r32f", BLUR=0, ESS=1)
    assert f"binding = {IMAGE_LAYERS}) uniform writeonly image2DArray u_T_layers" in src
