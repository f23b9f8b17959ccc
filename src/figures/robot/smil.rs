//! Animated stick figures as SVG with SMIL `<animate>` on each line's end points: one writer for
//! every robot (the three-link biped's walk, RABBIT's), which plays in browsers, also from
//! `file://`, and needs no video encoder.

use crate::output::fmt_num;

/// One end point to the other (m, world frame).
pub type Segment = ((f64, f64), (f64, f64));

/// One animated line: a link of one robot, its position at every frame.
#[derive(Debug)]
pub struct Track {
    /// Its tooltip ("true leg A").
    pub title: String,
    /// Stroke colour (SVG).
    pub color: &'static str,
    /// Stroke width (px).
    pub width: u32,
    /// Dashed (the estimated robot) or solid (the true one).
    pub dashed: bool,
    /// Where it is at each frame.
    pub frames: Vec<Segment>,
}

/// The window shown, in metres, and its scale.
#[derive(Clone, Copy, Debug)]
pub struct Window {
    /// Left edge (m).
    pub x0: f64,
    /// Right edge (m).
    pub x1: f64,
    /// Bottom edge (m, below the ground).
    pub z0: f64,
    /// Top edge (m).
    pub z1: f64,
    /// Pixels per metre.
    pub scale: f64,
}

/// One decimal of a pixel: the SVG's coordinates.
pub fn px(v: f64) -> String {
    let r = (v * 10.0).round() / 10.0;
    fmt_num(if r == 0.0 { 0.0 } else { r })
}

/// The animated SVG: a white page, the ground, every track animated over `duration` seconds of
/// playback (looping), a time bar, `header` at the top and `footer` above the time bar.
pub fn svg(
    win: Window,
    title: &str,
    header: &str,
    footer: &str,
    duration: f64,
    tracks: &[Track],
) -> String {
    let (w, h) = (
        (win.x1 - win.x0) * win.scale,
        (win.z1 - win.z0) * win.scale + 60.0,
    );
    let mx = |x: f64| px((x - win.x0) * win.scale);
    let mz = |z: f64| px((win.z1 - z) * win.scale);
    let mut s = String::new();
    s.push_str(&format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\">\n",
        px(w),
        px(h),
        px(w),
        px(h)
    ));
    s.push_str(&format!("<title>{title}</title>\n"));
    s.push_str("<rect x=\"0\" y=\"0\" width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
    s.push_str(&format!(
        "<rect x=\"0\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#ebe1cd\"/>\n",
        mz(0.0),
        px(w),
        px(-win.z0 * win.scale)
    ));
    s.push_str(&format!(
        "<line x1=\"0\" y1=\"{0}\" x2=\"{1}\" y2=\"{0}\" stroke=\"#785a32\" stroke-width=\"2\"/>\n",
        mz(0.0),
        px(w)
    ));
    for t in tracks {
        let Some(first) = t.frames.first() else {
            continue;
        };
        let dash = if t.dashed {
            " stroke-dasharray=\"10 6\""
        } else {
            ""
        };
        s.push_str(&format!(
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"{}\" stroke-linecap=\"round\"{dash}>\n<title>{}</title>\n",
            mx(first.0.0),
            mz(first.0.1),
            mx(first.1.0),
            mz(first.1.1),
            t.color,
            t.width,
            t.title
        ));
        for (attr, get) in [("x1", 0usize), ("y1", 1), ("x2", 2), ("y2", 3)] {
            let values: Vec<String> = t
                .frames
                .iter()
                .map(|(a, b)| match get {
                    0 => mx(a.0),
                    1 => mz(a.1),
                    2 => mx(b.0),
                    _ => mz(b.1),
                })
                .collect();
            s.push_str(&format!(
                "<animate attributeName=\"{attr}\" dur=\"{}s\" repeatCount=\"indefinite\" calcMode=\"linear\" values=\"{}\"/>\n",
                px(duration),
                values.join(";")
            ));
        }
        s.push_str("</line>\n");
    }
    let bar_y = px(h - 30.0);
    s.push_str(&format!(
        "<rect x=\"20\" y=\"{bar_y}\" width=\"0\" height=\"8\" fill=\"#d62728\"><animate attributeName=\"width\" dur=\"{}s\" repeatCount=\"indefinite\" values=\"0;{}\"/></rect>\n",
        px(duration),
        px(w - 40.0)
    ));
    s.push_str(&format!(
        "<text x=\"20\" y=\"{}\" font-family=\"sans-serif\" font-size=\"15\">{footer}</text>\n",
        px(h - 40.0),
    ));
    s.push_str(&format!(
        "<text x=\"20\" y=\"26\" font-family=\"sans-serif\" font-size=\"20\">{header}</text>\n"
    ));
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_track_is_animated_through_every_frame_and_empty_tracks_are_skipped() {
        let win = Window {
            x0: -1.0,
            x1: 1.0,
            z0: -0.1,
            z1: 1.0,
            scale: 100.0,
        };
        let moving = Track {
            title: "true link".into(),
            color: "#000000",
            width: 3,
            dashed: false,
            frames: vec![((0.0, 0.0), (0.0, 1.0)), ((0.0, 0.0), (0.5, 0.5))],
        };
        let empty = Track {
            title: "nothing".into(),
            color: "#ff0000",
            width: 1,
            dashed: true,
            frames: vec![],
        };
        let s = svg(win, "t", "top", "bottom", 2.0, &[moving, empty]);
        assert_eq!(
            s.matches("<line x1=").count(),
            2,
            "ground line and one track"
        );
        assert!(!s.contains("nothing"));
        // x2 goes from 0 m to 0.5 m: 100 px to 150 px; y2 from 1 m to 0.5 m above the ground.
        assert!(s.contains("attributeName=\"x2\" dur=\"2s\" repeatCount=\"indefinite\" calcMode=\"linear\" values=\"100;150\""));
        assert!(s.contains("attributeName=\"y2\" dur=\"2s\" repeatCount=\"indefinite\" calcMode=\"linear\" values=\"0;50\""));
        assert!(s.ends_with("</svg>\n"));
    }
}
