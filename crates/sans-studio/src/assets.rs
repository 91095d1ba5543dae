//! The page's files, built into the binary: the studio needs no network, no CDN and no
//! JavaScript toolchain. uPlot (plots) and three.js (the 3D view) are vendored under
//! `assets/vendor/` with their licences.

/// A file the page loads.
#[derive(Debug, Clone, Copy)]
pub struct Asset {
    /// The path it is served at.
    pub path: &'static str,
    /// Its media type.
    pub mime: &'static str,
    /// Its bytes.
    pub body: &'static [u8],
}

macro_rules! asset {
    ($path:literal, $mime:literal, $file:literal) => {
        Asset { path: $path, mime: $mime, body: include_bytes!(concat!("../assets/", $file)) }
    };
}

/// Every asset, by path.
pub static ASSETS: &[Asset] = &[
    asset!("/", "text/html; charset=utf-8", "index.html"),
    asset!("/favicon.svg", "image/svg+xml", "favicon.svg"),
    asset!("/studio.js", "text/javascript; charset=utf-8", "studio.js"),
    asset!("/studio.css", "text/css; charset=utf-8", "studio.css"),
    asset!("/view3d.js", "text/javascript; charset=utf-8", "view3d.js"),
    asset!("/vendor/uPlot.iife.min.js", "text/javascript; charset=utf-8", "vendor/uPlot.iife.min.js"),
    asset!("/vendor/uPlot.min.css", "text/css; charset=utf-8", "vendor/uPlot.min.css"),
    asset!("/vendor/uPlot.LICENSE", "text/plain; charset=utf-8", "vendor/uPlot.LICENSE"),
    asset!("/vendor/three.module.js", "text/javascript; charset=utf-8", "vendor/three.module.js"),
    asset!("/vendor/three.core.js", "text/javascript; charset=utf-8", "vendor/three.core.js"),
    asset!("/vendor/OrbitControls.js", "text/javascript; charset=utf-8", "vendor/OrbitControls.js"),
    asset!("/vendor/three.LICENSE", "text/plain; charset=utf-8", "vendor/three.LICENSE"),
];

/// The asset at `path` (`/index.html` is `/`).
#[must_use]
pub fn find(path: &str) -> Option<&'static Asset> {
    let path = match path {
        "/index.html" => "/",
        "/favicon.ico" => "/favicon.svg",
        p => p,
    };
    ASSETS.iter().find(|a| a.path == path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_asset_is_found_and_nothing_else_is() {
        for a in ASSETS {
            assert!(std::ptr::eq(find(a.path).unwrap(), a), "{}", a.path);
            assert!(!a.body.is_empty(), "{}", a.path);
        }
        for bad in ["/../Cargo.toml", "/vendor/../../src/lib.rs", "/etc/passwd", "//studio.js", "/vendor/"] {
            assert!(find(bad).is_none(), "{bad}");
        }
    }
}
