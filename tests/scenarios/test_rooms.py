"""Room types inferred from a real region's objects (CVDN knows regions only by id)."""

from __future__ import annotations

import pytest

from scenarios.scene import load_matterport_scene, room_type


@pytest.mark.parametrize(
    "objects, kind",
    [
        (("bed", "lamp", "pillow"), "bedroom"),
        (("nightstand",), "bedroom"),
        (("toilet", "sink", "towel"), "bathroom"),
        (("stove", "sink"), "kitchen"),
        (("fridge",), "kitchen"),
        (("washingmachine",), "laundry room"),
        (("sofa", "tv"), "living room"),
        (("fireplace",), "living room"),
        (("bed", "sofa"), "bedroom"),  # the strong evidence wins over the weak
        (("bed", "stove"), None),  # two types: no clear evidence
        (("toilet", "fridge"), None),
        (("sink", "towel", "lamp"), None),  # nothing that names a room
        ((), None),
    ],
)
def test_room_type(objects, kind):
    assert room_type(objects) == kind


def test_real_house_rooms_have_names_where_the_evidence_is_clear(data_dir):
    scene = load_matterport_scene(data_dir, "VVfe2KiqLaN", with_games=False)
    for region, label in scene.region_label.items():
        objs = scene.region_objects.get(region, ())
        assert label == (room_type(objs) or f"room {region}")
    named = [lb for lb in scene.region_label.values() if not lb.startswith("room ")]
    assert named, "some region of the house should get a type from its objects"
