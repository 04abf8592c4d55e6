"""Navigator: mission validation, storage, execution, RTL/takeoff/land/loiter, geofence."""
