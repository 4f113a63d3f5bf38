"""Writers of robot descriptions: a task's hand, object and contacts as URDF (and MJCF)."""
