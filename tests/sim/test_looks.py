"""Textures, drawn appearances and lighting, without a renderer."""

import numpy as np
import pytest

from graspdata.sim import textures
from graspdata.sim.appearance import AppearanceConfig, draw_look
from graspdata.sim.lighting import Light, LightingConfig, draw_light
from graspdata.sim.randomize import COMPONENTS, parse_components


@pytest.mark.parametrize("kind", textures.KINDS[1:])
def test_textures_are_cached_tileable_patterns_in_the_unit_range(kind):
    image = textures.texture(kind, 1)
    assert image is textures.texture(kind, 1) and image.shape == (textures.SIZE, textures.SIZE)
    assert 0 <= image.min() < 0.2 and 0.8 < image.max() <= 1
    assert not np.array_equal(image, textures.texture(kind, 2)) or kind == "checker"
    x = np.array([3.25, 100.0, 511.5])
    y = np.array([7.0, 0.5, 200.0])
    same = textures.sample(image, x + textures.SIZE * 3, y - textures.SIZE)
    assert np.allclose(textures.sample(image, x, y), same, atol=1e-5)  # sampling wraps


def test_a_surface_blends_its_two_colours_and_a_plain_one_is_constant():
    surface = textures.Surface("noise", ((0.8, 0.2, 0.1), (0.2, 0.2, 0.5)), variant=0, tile=0.3)
    x, y = np.random.default_rng(0).uniform(-1, 1, (2, 1000))
    colour = surface.colour(x, y)
    assert colour.shape == (1000, 3) and np.ptp(colour[:, 0]) > 0.3
    assert np.allclose(colour[:, 1], 0.2) and (colour >= 0.1 - 1e-6).all()
    assert np.allclose(surface.colour(x + 0.3, y), surface.colour(x, y), atol=1e-4)  # one tile per 0.3 m
    plain = textures.Surface("plain", ((0.5, 0.4, 0.3), (0.5, 0.4, 0.3)))
    assert np.allclose(plain.colour(x, y), [0.5, 0.4, 0.3]) and np.allclose(plain.reference, [0.5, 0.4, 0.3])


def test_looks_are_reproducible_and_cover_every_style():
    config = AppearanceConfig()
    a = draw_look(np.random.default_rng(3), config, [5, 6, 7])
    b = draw_look(np.random.default_rng(3), config, [5, 6, 7])
    assert a.record() == b.record() and list(a.objects) == [5, 6, 7]
    kinds, patches = set(), 0
    for seed in range(60):
        look = draw_look(np.random.default_rng(seed), config, [1, 2])
        kinds |= {look.table.kind} | {s.kind for s in look.objects.values()}
        patches += len(look.patches)
        colours = [look.table.colours, look.floor.colours, *(s.colours for s in look.objects.values())]
        assert all(0 <= c <= 1 for pair in colours for rgb in pair for c in rgb)
        assert all(np.hypot(*p.centre) <= config.patch_spread for p in look.patches)
    assert kinds == set(textures.KINDS) and patches > 60


def test_light_directions_stay_in_their_cone_and_neutral_jitter_changes_no_pixel():
    config = LightingConfig(cone_deg=20)
    for seed in range(50):
        light = draw_light(np.random.default_rng(seed), config)
        assert np.degrees(np.arccos(light.direction[2])) <= 20 + 1e-9
        assert np.linalg.norm(light.direction) == pytest.approx(1)
    neutral = Light((0, 0, 1), 0.5, 0.5, 0.0, (1, 1, 1), 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0)
    rgb = np.random.default_rng(0).integers(0, 256, (30, 40, 3), dtype=np.uint8)
    assert np.array_equal(neutral.apply(rgb, np.random.default_rng(0)), rgb)
    dark = Light((0, 0, 1), 0.5, 0.5, 0.0, (0.5, 0.5, 0.5), 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0)
    assert np.abs(dark.apply(rgb, np.random.default_rng(0)).astype(int) - rgb // 2).max() <= 1


@pytest.mark.parametrize(
    ("text", "parsed"),
    [
        ("none", ()),
        ("all", COMPONENTS),
        ("depth,appearance", ("appearance", "depth")),
        ("camera", ("camera",)),
    ],
)
def test_randomize_lists_parse_in_component_order(text, parsed):
    assert parse_components(text) == parsed


@pytest.mark.parametrize("text", ["", "colour", "appearance,", "all,depth"])
def test_unknown_randomize_lists_are_refused(text):
    with pytest.raises(ValueError, match="comma list"):
        parse_components(text)
