"""voom: RGB-D object SLAM (VOOM) from Python.

The C++ library's voom::System with numpy arrays in and out::

    import voom
    with voom.System("camera.yaml", mapping="sequential") as slam:
        for color, depth, t in frames:          # H x W x 3 uint8 BGR, H x W uint16 raw or float32 m
            state = slam.track(color, depth, t)  # voom.TrackState.OK, ...
    poses = slam.trajectory()                   # N x 8 TUM rows [t tx ty tz qx qy qz qw]
    points = slam.points()                      # N x 3
    slam.save_map("map.voom")
    print(voom.ate("groundtruth.txt", poses)["rmse"])

Errors are voom.Error subclasses carrying voom's messages: InputError and ConfigError (also
ValueError), OutputError (also OSError), UsageError, InternalError. The README's "Python"
section has more; every function has a docstring.
"""

from ._voom import (  # noqa: F401
    __version__,
    ConfigError,
    Detection,
    Error,
    InputError,
    InternalError,
    Map,
    OutputError,
    Sequence,
    System,
    TrackState,
    UsageError,
    ate,
    load_map,
    read_detections,
    read_trajectory,
    rpe,
    write_trajectory,
)

__all__ = [
    "ConfigError",
    "Detection",
    "Error",
    "InputError",
    "InternalError",
    "Map",
    "OutputError",
    "Sequence",
    "System",
    "TrackState",
    "UsageError",
    "ate",
    "load_map",
    "read_detections",
    "read_trajectory",
    "rpe",
    "write_trajectory",
]
