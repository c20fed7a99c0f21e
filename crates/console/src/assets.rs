//! What the console serves from inside the binary (no network needed): the live page, the
//! recordings browser, the icon, and the two documents BlueOS and Cockpit ask an extension for
//! (`/register_service`, `/cockpit_extras.json`).

use serde_json::{json, Value};

/// The live console page (`?compact=1`: the Cockpit widget's view; `?video=snapshot|off`), as
/// written: [`console_page`] is what is served.
pub const CONSOLE: &str = include_str!("../assets/console.html");
/// The recordings browser of `diversign serve`, as written: [`browser_page`] is what is served.
pub const BROWSER: &str = include_str!("../assets/browser.html");

/// Where a page's script takes the label colours (core's palette, one for every picture).
const COLORS_SLOT: &str = "/*LABEL_COLORS*/{}";

/// A page as served: its colour slot filled from the palette.
fn served(page: &str) -> String {
    page.replace(COLORS_SLOT, &diversign_core::palette::label_colors_json())
}

/// The live console page as served.
pub fn console_page() -> String {
    served(CONSOLE)
}

/// The recordings browser as served.
pub fn browser_page() -> String {
    served(BROWSER)
}
/// The icon.
pub const ICON: &str = include_str!("../assets/icon.svg");

/// Where the project is published, for BlueOS's menu: set by the build (`DIVERSIGN_SOURCE_URL`,
/// the BlueOS image's SOURCE_URL); without it a reserved address that resolves nowhere, because
/// the project has no public home yet.
pub const SOURCE_URL: &str = match option_env!("DIVERSIGN_SOURCE_URL") {
    Some(u) => u,
    None => "https://diversign.invalid/source",
};

/// BlueOS's `GET /register_service`: how the extension appears in BlueOS's menu.
pub fn register_service() -> Value {
    json!({
        "name": "diversign",
        "description": "Hand-gesture control of the vehicle by a diver: live recognition, the interaction logic, commands, recording.",
        "icon": "mdi-hand-back-right",
        "company": "diversign",
        "version": env!("CARGO_PKG_VERSION"),
        "webpage": SOURCE_URL,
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
