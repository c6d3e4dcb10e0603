"""Environments of the synthetic world: what makes one domain differ from another.

An environment fixes everything a real dataset fixes: camera (intrinsics, image size, mounting
height, frame rate), city layout (block sizes, street widths, building heights, clutter),
appearance (texture families, colours, sun, sky, exposure, sensor noise) and driving style (speed
profile, stops, which side of the road). Scenes of one environment differ only by their seed.

Users add their own environment in config, in one of two equivalent ways. Wherever an environment
is accepted (``dataset.environment``, ``cslam synth --env``), give

- a built-in name (``cslam list environments``), or
- a mapping of :class:`EnvironmentSpec` fields, inline in a Hydra config or as a YAML file whose
  path is passed instead of a name. ``base: <built-in name>`` starts from that environment and
  overrides only the fields given; without ``base`` every field must be given. ``name`` is
  required: it labels the scenes and seeds them, so two environments must not share it.

For example ``conf/environment/snowy_kitti.yaml`` (composed with
``python train.py +environment@dataset.environment=snowy_kitti``)::

    name: snowy_kitti
    base: kitti_like
    description: KITTI-like suburb under snow
    lot_colour: [0.92, 0.93, 0.96]
    sun_elevation_deg: 15.0
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import yaml

from continual_slam.registry import UnknownNameError

RGB = tuple[float, float, float]
Range = tuple[float, float]

# Material families of building facades; the renderer's texture functions are indexed by them.
FACADE_FAMILIES = ("plaster", "brick", "concrete", "glass", "siding")


@dataclass(frozen=True)
class EnvironmentSpec:
    """One domain of the synthetic world. Ranges are (min, max) drawn per scene or per object.

    Camera: intrinsics are given as ratios of the native image size, so a scene rendered at
    another size sees the same field of view (as if the native image were resized).
    """

    name: str
    description: str
    # camera
    image_height: int
    image_width: int
    focal_x_ratio: float  # fx / image_width
    focal_y_ratio: float  # fy / image_height
    principal_point_ratio: tuple[float, float]  # (cx / width, cy / height)
    camera_height_m: float
    camera_pitch_deg: float  # mounting tilt, positive = looking down
    fps: float
    time_jitter_s: float  # std of the timestamp jitter around the nominal 1 / fps
    # driving
    cruise_speed_mps: Range
    accel_mps2: float
    decel_mps2: float
    lateral_accel_mps2: float  # bounds the speed through turns
    turn_radius_m: float
    turn_probability: float  # at each intersection of an open (non-loop) route
    stop_probability: float  # stop (traffic light) before an intersection
    stop_duration_s: Range
    start_from_rest_probability: float
    drive_on_left: bool
    # layout
    block_length_m: Range
    street_width_m: Range
    sidewalk_width_m: float
    park_probability: float  # a block without buildings, with trees on grass
    building_height_m: Range
    building_width_m: Range
    building_depth_m: Range
    setback_m: Range  # facade behind the sidewalk (front gardens)
    gap_probability: float  # gap between two neighbouring buildings
    parked_cars_per_100m: float
    trees_per_100m: float
    pole_spacing_m: float
    # appearance
    facade_families: tuple[str, ...]
    facade_colours: tuple[RGB, ...]
    window_colour: RGB
    road_colour: RGB
    marking_colour: RGB
    sidewalk_colour: RGB
    lot_colour: RGB  # ground of front gardens, courtyards and parks
    foliage_colour: RGB
    car_colours: tuple[RGB, ...]
    crosswalks: bool
    sky_zenith_colour: RGB
    sky_horizon_colour: RGB
    sun_azimuth_deg: float
    sun_elevation_deg: float
    sun_colour: RGB
    sun_intensity: float
    ambient_colour: RGB
    ambient_intensity: float
    haze_distance_m: float  # e-folding distance of the haze; inf for none
    exposure: float
    gamma: float
    saturation: float
    white_balance: RGB
    vignetting: float  # relative darkening at the image corners
    noise_std: float  # per-pixel sensor noise, fresh every frame
    seed: int = 0  # shifts every scene's seed; change it for a new set of scenes

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def native_size(self) -> tuple[int, int]:
        """(height, width) of the environment's camera."""
        return self.image_height, self.image_width

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON/YAML-able fields (tuples become lists)."""
        return _to_lists(asdict(self))

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> EnvironmentSpec:
        """An environment from a mapping of fields, optionally starting from ``base``."""
        values = _to_tuples(dict(mapping))
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known - {"base"})
        if unknown:
            raise ValueError(
                f"unknown environment field(s) {', '.join(unknown)}; valid fields: "
                f"base, {', '.join(sorted(known))}"
            )
        if "name" not in values:
            raise ValueError("an environment defined in config needs a 'name'")
        base = values.pop("base", None)
        if base is not None:
            return replace(get_environment(str(base)), **values)
        missing = sorted(
            f.name for f in fields(cls) if f.name not in values and f.name not in ("seed",)
        )
        if missing:
            raise ValueError(
                f"environment {values['name']!r} has no 'base' and lacks field(s) "
                f"{', '.join(missing)}; give 'base: <built-in name>' to inherit them"
            )
        return cls(**values)


def _to_tuples(value: Any) -> Any:
    """Lists (YAML, OmegaConf ListConfig) to tuples, recursively, so specs stay hashable."""
    if isinstance(value, Mapping):
        return {str(k): _to_tuples(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)) or type(value).__name__ == "ListConfig":
        return tuple(_to_tuples(v) for v in value)
    return value


def _to_lists(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _to_lists(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_lists(v) for v in value]
    return value


def _validate(env: EnvironmentSpec) -> None:
    def fail(message: str) -> None:
        raise ValueError(f"environment {env.name!r}: {message}")

    if not env.name or any(c in env.name for c in "/\\ "):
        fail("name must be non-empty without spaces or slashes (it names cache folders)")
    for name in ("image_height", "image_width"):
        if int(getattr(env, name)) < 8:
            fail(f"{name} must be at least 8 pixels")
    positive = (
        "focal_x_ratio focal_y_ratio camera_height_m fps accel_mps2 decel_mps2 "
        "lateral_accel_mps2 turn_radius_m sidewalk_width_m pole_spacing_m exposure gamma"
    ).split()
    for name in positive:
        if not float(getattr(env, name)) > 0:
            fail(f"{name} must be positive, got {getattr(env, name)}")
    for name in (
        "cruise_speed_mps stop_duration_s block_length_m street_width_m building_height_m "
        "building_width_m building_depth_m setback_m"
    ).split():
        low, high = getattr(env, name)
        if not 0 <= low <= high:
            fail(f"{name} must be a range (min, max) with 0 <= min <= max, got {(low, high)}")
    for name in (
        "turn_probability stop_probability start_from_rest_probability park_probability "
        "gap_probability"
    ).split():
        if not 0 <= getattr(env, name) <= 1:
            fail(f"{name} must be a probability in [0, 1]")
    if env.cruise_speed_mps[0] <= 0:
        fail("cruise_speed_mps must be positive")
    if env.street_width_m[0] < 8.0:
        fail("streets narrower than 8 m leave no room for a driving lane beside parked cars")
    if env.block_length_m[0] < 4 * env.turn_radius_m:
        fail("block_length_m must be at least four turn radii (turns at both ends of a block)")
    unknown = sorted(set(env.facade_families) - set(FACADE_FAMILIES))
    if unknown or not env.facade_families:
        fail(f"facade_families must be taken from {', '.join(FACADE_FAMILIES)}, got {unknown}")
    if not env.facade_colours or not env.car_colours:
        fail("facade_colours and car_colours need at least one colour each")
    if not math.isinf(env.haze_distance_m) and env.haze_distance_m <= 0:
        fail("haze_distance_m must be positive (or inf for no haze)")


_BUILTIN: dict[str, EnvironmentSpec] = {}


def _builtin(env: EnvironmentSpec) -> None:
    _BUILTIN[env.name] = env


_builtin(
    EnvironmentSpec(
        name="cityscapes_like",
        description="German inner city, 2:1 narrow-angle camera at 17 Hz, bright overcast "
        "(the pre-training environment)",
        image_height=128,
        image_width=256,
        focal_x_ratio=1.105,
        focal_y_ratio=2.21,
        principal_point_ratio=(0.536, 0.501),
        camera_height_m=1.22,
        camera_pitch_deg=1.5,
        fps=17.0,
        time_jitter_s=0.001,
        cruise_speed_mps=(5.0, 8.5),
        accel_mps2=1.6,
        decel_mps2=2.4,
        lateral_accel_mps2=2.0,
        turn_radius_m=7.0,
        turn_probability=0.4,
        stop_probability=0.3,
        stop_duration_s=(1.5, 4.0),
        start_from_rest_probability=0.5,
        drive_on_left=False,
        block_length_m=(40.0, 75.0),
        street_width_m=(12.0, 18.0),
        sidewalk_width_m=3.5,
        park_probability=0.06,
        building_height_m=(12.0, 24.0),
        building_width_m=(10.0, 24.0),
        building_depth_m=(10.0, 16.0),
        setback_m=(0.0, 0.4),
        gap_probability=0.08,
        parked_cars_per_100m=9.0,
        trees_per_100m=3.0,
        pole_spacing_m=28.0,
        facade_families=("plaster", "concrete", "plaster", "brick"),
        facade_colours=(
            (0.78, 0.74, 0.66),
            (0.70, 0.70, 0.68),
            (0.83, 0.78, 0.62),
            (0.62, 0.64, 0.66),
            (0.80, 0.70, 0.60),
            (0.72, 0.76, 0.72),
        ),
        window_colour=(0.22, 0.25, 0.28),
        road_colour=(0.36, 0.36, 0.37),
        marking_colour=(0.85, 0.85, 0.82),
        sidewalk_colour=(0.58, 0.52, 0.50),
        lot_colour=(0.50, 0.50, 0.47),
        foliage_colour=(0.30, 0.40, 0.22),
        car_colours=((0.15, 0.15, 0.16), (0.75, 0.75, 0.76), (0.30, 0.32, 0.40), (0.55, 0.1, 0.1)),
        crosswalks=True,
        sky_zenith_colour=(0.62, 0.70, 0.80),
        sky_horizon_colour=(0.86, 0.88, 0.90),
        sun_azimuth_deg=140.0,
        sun_elevation_deg=45.0,
        sun_colour=(1.0, 0.98, 0.94),
        sun_intensity=0.45,
        ambient_colour=(0.92, 0.95, 1.0),
        ambient_intensity=0.70,
        haze_distance_m=500.0,
        exposure=1.0,
        gamma=1.0,
        saturation=0.75,
        white_balance=(0.98, 1.02, 1.0),
        vignetting=0.05,
        noise_std=0.003,
    )
)

_builtin(
    EnvironmentSpec(
        name="kitti_like",
        description="Sunny Karlsruhe-style suburb, houses with gardens and trees, wide-angle "
        "3.3:1 camera at 10 Hz",
        image_height=96,
        image_width=320,
        focal_x_ratio=0.579,
        focal_y_ratio=1.91,
        principal_point_ratio=(0.489, 0.492),
        camera_height_m=1.65,
        camera_pitch_deg=0.0,
        fps=10.0,
        time_jitter_s=0.002,
        cruise_speed_mps=(7.5, 11.5),
        accel_mps2=1.4,
        decel_mps2=2.2,
        lateral_accel_mps2=2.5,
        turn_radius_m=7.5,
        turn_probability=0.35,
        stop_probability=0.15,
        stop_duration_s=(2.0, 5.0),
        start_from_rest_probability=0.3,
        drive_on_left=False,
        block_length_m=(55.0, 95.0),
        street_width_m=(11.0, 15.0),
        sidewalk_width_m=2.5,
        park_probability=0.12,
        building_height_m=(5.0, 10.0),
        building_width_m=(9.0, 16.0),
        building_depth_m=(8.0, 12.0),
        setback_m=(2.0, 7.0),
        gap_probability=0.45,
        parked_cars_per_100m=5.0,
        trees_per_100m=9.0,
        pole_spacing_m=30.0,
        facade_families=("siding", "plaster", "plaster", "brick"),
        facade_colours=(
            (0.95, 0.93, 0.86),
            (0.93, 0.82, 0.62),
            (0.85, 0.88, 0.90),
            (0.90, 0.70, 0.55),
            (0.80, 0.85, 0.70),
        ),
        window_colour=(0.16, 0.20, 0.26),
        road_colour=(0.40, 0.39, 0.38),
        marking_colour=(0.95, 0.95, 0.92),
        sidewalk_colour=(0.66, 0.64, 0.60),
        lot_colour=(0.38, 0.55, 0.22),
        foliage_colour=(0.22, 0.42, 0.12),
        car_colours=((0.85, 0.85, 0.86), (0.10, 0.10, 0.12), (0.60, 0.62, 0.66), (0.15, 0.25, 0.5)),
        crosswalks=False,
        sky_zenith_colour=(0.30, 0.50, 0.85),
        sky_horizon_colour=(0.72, 0.82, 0.95),
        sun_azimuth_deg=220.0,
        sun_elevation_deg=35.0,
        sun_colour=(1.0, 0.96, 0.88),
        sun_intensity=0.95,
        ambient_colour=(0.80, 0.88, 1.0),
        ambient_intensity=0.40,
        haze_distance_m=900.0,
        exposure=1.15,
        gamma=1.1,
        saturation=1.15,
        white_balance=(1.0, 1.0, 0.96),
        vignetting=0.15,
        noise_std=0.004,
    )
)

_builtin(
    EnvironmentSpec(
        name="robotcar_like",
        description="Grey Oxford-style town centre, brick and limestone terraces, narrow streets, "
        "left-hand traffic, dim noisy 4:3 camera at 16 Hz",
        image_height=120,
        image_width=160,
        focal_x_ratio=0.768,
        focal_y_ratio=1.024,
        principal_point_ratio=(0.503, 0.505),
        camera_height_m=1.85,
        camera_pitch_deg=3.0,
        fps=16.0,
        time_jitter_s=0.0015,
        cruise_speed_mps=(3.5, 7.0),
        accel_mps2=1.2,
        decel_mps2=2.0,
        lateral_accel_mps2=2.2,
        turn_radius_m=6.0,
        turn_probability=0.5,
        stop_probability=0.3,
        stop_duration_s=(2.0, 5.0),
        start_from_rest_probability=0.7,
        drive_on_left=True,
        block_length_m=(30.0, 60.0),
        street_width_m=(9.0, 12.0),
        sidewalk_width_m=2.0,
        park_probability=0.04,
        building_height_m=(8.0, 16.0),
        building_width_m=(5.0, 10.0),
        building_depth_m=(8.0, 12.0),
        setback_m=(0.0, 0.8),
        gap_probability=0.05,
        parked_cars_per_100m=12.0,
        trees_per_100m=1.5,
        pole_spacing_m=22.0,
        facade_families=("brick", "brick", "plaster", "concrete"),
        facade_colours=(
            (0.55, 0.30, 0.22),
            (0.62, 0.36, 0.25),
            (0.78, 0.70, 0.52),
            (0.70, 0.64, 0.50),
            (0.48, 0.28, 0.24),
        ),
        window_colour=(0.12, 0.13, 0.15),
        road_colour=(0.30, 0.30, 0.31),
        marking_colour=(0.80, 0.78, 0.55),
        sidewalk_colour=(0.50, 0.50, 0.50),
        lot_colour=(0.40, 0.42, 0.38),
        foliage_colour=(0.20, 0.30, 0.18),
        car_colours=((0.20, 0.22, 0.25), (0.65, 0.65, 0.66), (0.40, 0.10, 0.12), (0.9, 0.9, 0.9)),
        crosswalks=True,
        sky_zenith_colour=(0.62, 0.64, 0.68),
        sky_horizon_colour=(0.76, 0.77, 0.78),
        sun_azimuth_deg=170.0,
        sun_elevation_deg=30.0,
        sun_colour=(0.95, 0.95, 1.0),
        sun_intensity=0.18,
        ambient_colour=(0.90, 0.93, 1.0),
        ambient_intensity=0.80,
        haze_distance_m=260.0,
        exposure=0.85,
        gamma=1.0,
        saturation=0.70,
        white_balance=(0.92, 0.98, 1.08),
        vignetting=0.30,
        noise_std=0.008,
    )
)

_builtin(
    EnvironmentSpec(
        name="downtown_like",
        description="Glass-and-concrete towers at dusk, wide avenues, warm low sun, very "
        "wide-angle camera at 12 Hz, stop-and-go traffic",
        image_height=112,
        image_width=224,
        focal_x_ratio=0.50,
        focal_y_ratio=1.0,
        principal_point_ratio=(0.5, 0.5),
        camera_height_m=1.40,
        camera_pitch_deg=-2.0,
        fps=12.0,
        time_jitter_s=0.0005,
        cruise_speed_mps=(4.5, 8.5),
        accel_mps2=1.0,
        decel_mps2=1.8,
        lateral_accel_mps2=2.0,
        turn_radius_m=8.0,
        turn_probability=0.4,
        stop_probability=0.35,
        stop_duration_s=(1.5, 5.0),
        start_from_rest_probability=1.0,
        drive_on_left=False,
        block_length_m=(45.0, 70.0),
        street_width_m=(16.0, 20.0),
        sidewalk_width_m=4.5,
        park_probability=0.05,
        building_height_m=(30.0, 90.0),
        building_width_m=(20.0, 40.0),
        building_depth_m=(18.0, 28.0),
        setback_m=(0.0, 3.0),
        gap_probability=0.15,
        parked_cars_per_100m=3.0,
        trees_per_100m=2.0,
        pole_spacing_m=35.0,
        facade_families=("glass", "glass", "concrete"),
        facade_colours=(
            (0.25, 0.35, 0.45),
            (0.45, 0.50, 0.55),
            (0.35, 0.42, 0.40),
            (0.60, 0.58, 0.55),
        ),
        window_colour=(0.55, 0.45, 0.30),
        road_colour=(0.22, 0.22, 0.24),
        marking_colour=(0.90, 0.85, 0.60),
        sidewalk_colour=(0.45, 0.43, 0.42),
        lot_colour=(0.35, 0.33, 0.32),
        foliage_colour=(0.18, 0.25, 0.12),
        car_colours=((0.05, 0.05, 0.06), (0.8, 0.75, 0.2), (0.55, 0.55, 0.6)),
        crosswalks=True,
        sky_zenith_colour=(0.18, 0.22, 0.45),
        sky_horizon_colour=(0.95, 0.62, 0.38),
        sun_azimuth_deg=260.0,
        sun_elevation_deg=10.0,
        sun_colour=(1.0, 0.65, 0.35),
        sun_intensity=0.9,
        ambient_colour=(0.55, 0.60, 0.90),
        ambient_intensity=0.45,
        haze_distance_m=700.0,
        exposure=1.2,
        gamma=0.9,
        saturation=1.05,
        white_balance=(1.05, 1.0, 0.95),
        vignetting=0.20,
        noise_std=0.005,
    )
)


def list_environments() -> list[tuple[str, str]]:
    """Built-in environments as (name, one-line description), sorted by name."""
    return [(name, _BUILTIN[name].description) for name in sorted(_BUILTIN)]


def get_environment(name: str) -> EnvironmentSpec:
    """A built-in environment by name, or one defined in a YAML file given by its path.

    Unknown names raise :class:`~continual_slam.registry.UnknownNameError` listing the valid ones.
    """
    if name in _BUILTIN:
        return _BUILTIN[name]
    if name.endswith((".yaml", ".yml")):
        path = Path(name).expanduser()
        if not path.is_file():
            raise FileNotFoundError(f"environment file {path} does not exist")
        content = yaml.safe_load(path.read_text())
        if not isinstance(content, Mapping):
            raise ValueError(f"environment file {path} must hold a mapping of fields")
        try:
            return EnvironmentSpec.from_mapping(content)
        except (TypeError, ValueError, KeyError) as error:
            raise ValueError(f"environment file {path}: {error}") from error
    close = difflib.get_close_matches(name, _BUILTIN, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise UnknownNameError(
        f"unknown environment {name!r}.{hint} Valid names: {', '.join(sorted(_BUILTIN))} "
        "(or the path of an environment YAML file)"
    )


def resolve_environment(environment: str | Mapping[str, Any] | EnvironmentSpec) -> EnvironmentSpec:
    """An environment from a name, a YAML path, a mapping of fields (config) or a spec."""
    if isinstance(environment, EnvironmentSpec):
        return environment
    if isinstance(environment, str):
        return get_environment(environment)
    if isinstance(environment, Mapping):
        return EnvironmentSpec.from_mapping(environment)
    raise TypeError(
        f"an environment is a name, a YAML path or a mapping of fields, got {type(environment)}"
    )
