//! The `.html` output: `page.html` (layout and style) with `page.js` (the player) and
//! the packed plan (`pack::data`) put in. One file that needs nothing else: no network,
//! no external script or font.

use super::pack;
use super::plan::Plan;

const TEMPLATE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("page.js");

/// The page of `plan`.
pub fn html(plan: &Plan) -> String {
    // In a <script> element only `</` can end it early; `<\/` means the same in JSON.
    let data = pack::data(plan).to_string().replace("</", "<\\/");
    let title = format!("{}: {} agents, {} timesteps", plan.name, plan.agents(), plan.steps.len());
    let mut out = String::with_capacity(TEMPLATE.len() + SCRIPT.len() + data.len());
    let mut rest = TEMPLATE;
    // Each placeholder once, in this order.
    for (slot, text) in [("{{TITLE}}", escape(&title)), ("{{DATA}}", data), ("{{SCRIPT}}", SCRIPT.to_string())] {
        let at = rest.find(slot).expect("page.html holds every placeholder in order");
        out.push_str(&rest[..at]);
        out.push_str(&text);
        rest = &rest[at + slot.len()..];
    }
    out.push_str(rest);
    out
}

/// `text` safe inside HTML elements and attributes.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_template_has_each_placeholder_once_and_no_outside_reference() {
        for slot in ["{{TITLE}}", "{{DATA}}", "{{SCRIPT}}"] {
            assert_eq!(TEMPLATE.matches(slot).count(), 1, "{slot}");
        }
        for text in [TEMPLATE, SCRIPT] {
            for outside in ["http:", "https:", "src=", "@import", "url("] {
                assert!(!text.contains(outside), "the page refers outside itself: {outside}");
            }
        }
        assert!(!SCRIPT.contains("</script"), "page.js would end its own element");
    }

    #[test]
    fn text_is_escaped() {
        assert_eq!(escape("a<b & \"c\">"), "a&lt;b &amp; &quot;c&quot;&gt;");
    }
}
