//! What the simulator's integration tests share.

use lear_sim::{LidarConfig, SimConfig};

/// A short, small run: 0.4 s at 160×120 with a 16-beam LiDAR of 128 columns.
pub fn tiny() -> SimConfig {
    SimConfig {
        seconds: 0.4,
        width: 160,
        height: 120,
        lidar: LidarConfig { columns: 128, beams: 16, ..LidarConfig::default() },
        ..SimConfig::default()
    }
}
