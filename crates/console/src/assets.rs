//! What the console serves from inside the binary (no network needed): the live page, the
//! recordings browser, the icon, and the two documents BlueOS and Cockpit ask an extension for
//! (`/register_service`, `/cockpit_extras.json`).

use serde_json::{json, Value};

/// The live console page (`?compact=1`: the Cockpit widget's view; `?video=snapshot|off`).
pub const CONSOLE: &str = include_str!("../assets/console.html");
/// The recordings browser of `diversign serve`.
pub const BROWSER: &str = include_str!("../assets/browser.html");
/// The icon.
pub const ICON: &str = include_str!("../assets/icon.svg");

/// BlueOS's `GET /register_service`: how the extension appears in BlueOS's menu.
pub fn register_service() -> Value {
    json!({
        "name": "diversign",
        "description": "Hand-gesture control of the vehicle by a diver: live recognition, the interaction logic, commands, recording.",
        "icon": "mdi-hand-back-right",
        "company": "diversign",
        "version": env!("CARGO_PKG_VERSION"),
        "webpage": "https://github.com/diversign/diversign",
        "api": "/api/state",
        "works_in_relative_paths": true,
        "extras": { "cockpit": "/cockpit_extras.json" }
    })
}

/// Cockpit's extras: a widget that is an iframe of the compact console.
pub fn cockpit_extras() -> Value {
    json!({
        "targetSystem": "Cockpit",
        "targetCockpitApiVersion": "1.0.0",
        "targetActionsApiVersion": "1.0.0",
        "widgets": [{
            "name": "diversign",
            "iframeUrl": "/?compact=1",
            "iframeIcon": "/icon.svg",
            "version": env!("CARGO_PKG_VERSION"),
            "collapsibleContainerName": "diversign",
            "useExtensionPathAsBaseUrl": true
        }]
    })
}
