//! The layout a recording opens with: the 3-D map beside the tracker's images, the tracking
//! counters and log below them.

use super::frame::IMAGE;
use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel, Spatial2DView,
    Spatial3DView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};

/// The default layout.
pub fn layout() -> Blueprint {
    let image = |name: &str, layers: &[&str]| -> ContainerLike {
        Spatial2DView::new(name)
            .with_origin(IMAGE)
            .with_contents(layers.iter().map(|l| format!("$origin/{l}")))
            .into()
    };
    let images = Vertical::new([
        image(
            "colour: keypoints, person mask",
            &["colour", "mask", "keypoints/**"],
        ),
        Horizontal::new([
            image("thermal", &["thermal", "mask"]),
            image("depth", &["depth"]),
        ])
        .into(),
    ])
    .with_row_shares([0.6, 0.4]);
    let map = Spatial3DView::new("map")
        .with_origin("world")
        .with_contents([
            "+ $origin/**",
            "- $origin/camera/image/thermal",
            "- $origin/camera/image/mask",
            "- $origin/camera/image/depth",
            "- $origin/camera/image/keypoints/**",
        ]);
    let tracking = Horizontal::new([
        TimeSeriesView::new("tracking")
            .with_origin("tracking")
            .with_contents(["$origin/features", "$origin/inliers"])
            .into(),
        TextLogView::new("log").with_origin("tracking/log").into(),
    ]);
    Blueprint::new(
        Horizontal::new([
            map.into(),
            Vertical::new([images.into(), tracking.into()])
                .with_row_shares([0.72, 0.28])
                .into(),
        ])
        .with_column_shares([0.5, 0.5]),
    )
    // Following: a live stream shows the newest frame, a file opens at its last frame (the
    // finished map); play or scrub from there.
    // The views get the window; the entity tree and the selection are a click away.
    .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
    .with_time_panel(
        TimePanel::new()
            .with_timeline("frame")
            .with_play_state(PlayState::Following),
    )
}
