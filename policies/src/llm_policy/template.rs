//! The prompt template language: a small subset of Mustache, parsed once and rendered into the
//! text and image parts of one chat message.
//!
//! `{{name}}` inserts a variable, `{{#name}}…{{/name}}` keeps a block when the variable is set
//! and not empty, `{{^name}}…{{/name}}` when it is not, and `{{image:name}}` places an image
//! part. Nothing is escaped: the output is a prompt, not HTML. A block tag alone on its line
//! takes the line with it, so templates can be written one tag per line.

use crate::error::{PolicyError, Result};
use crate::llm::ContentPart;

/// One piece of a parsed template.
#[derive(Debug, Clone, PartialEq)]
enum Node {
    Text(String),
    Var(String),
    Image(String),
    Section {
        name: String,
        inverted: bool,
        body: Vec<Node>,
    },
}

/// What a template reads when it is rendered.
pub trait Variables {
    /// The value of a text variable; `None` (or empty) when it is not set.
    fn text(&self, name: &str) -> Option<String>;
    /// The parts an `{{image:name}}` stands for (images, with text between them); `None`
    /// when the image is not there.
    fn image(&self, name: &str) -> Option<Vec<ContentPart>>;
}

/// A parsed template.
#[derive(Debug, Clone, PartialEq)]
pub struct Template {
    nodes: Vec<Node>,
    origin: String,
}

impl Template {
    /// Parses `source`; `origin` (a file name) goes into the error of an unclosed or
    /// mismatched block.
    pub fn parse(source: &str, origin: &str) -> Result<Self> {
        let source = strip_standalone_tags(source);
        let mut stack: Vec<(String, bool, Vec<Node>)> = Vec::new();
        let mut nodes: Vec<Node> = Vec::new();
        let mut rest = source.as_str();
        let err = |message: String| PolicyError::Template {
            origin: origin.to_string(),
            message,
        };
        while let Some(open) = rest.find("{{") {
            let (text, after) = rest.split_at(open);
            if !text.is_empty() {
                nodes.push(Node::Text(text.to_string()));
            }
            let close = after
                .find("}}")
                .ok_or_else(|| err(format!("unclosed tag at {:?}", head(after))))?;
            let tag = after[2..close].trim();
            rest = &after[close + 2..];
            if let Some(name) = tag.strip_prefix('#').or_else(|| tag.strip_prefix('^')) {
                let inverted = tag.starts_with('^');
                stack.push((
                    name.trim().to_string(),
                    inverted,
                    std::mem::take(&mut nodes),
                ));
            } else if let Some(name) = tag.strip_prefix('/') {
                let (open_name, inverted, outer) = stack
                    .pop()
                    .ok_or_else(|| err(format!("{{{{/{name}}}}} closes no block")))?;
                if open_name != name.trim() {
                    return Err(err(format!(
                        "{{{{/{}}}}} closes the block {{{{#{open_name}}}}}",
                        name.trim()
                    )));
                }
                let body = std::mem::replace(&mut nodes, outer);
                nodes.push(Node::Section {
                    name: open_name,
                    inverted,
                    body,
                });
            } else if let Some(name) = tag.strip_prefix("image:") {
                nodes.push(Node::Image(name.trim().to_string()));
            } else if tag.is_empty() {
                return Err(err("an empty tag {{}}".into()));
            } else {
                nodes.push(Node::Var(tag.to_string()));
            }
        }
        if !rest.is_empty() {
            nodes.push(Node::Text(rest.to_string()));
        }
        if let Some((name, _, _)) = stack.pop() {
            return Err(err(format!("the block {{{{#{name}}}}} is never closed")));
        }
        Ok(Self {
            nodes,
            origin: origin.to_string(),
        })
    }

    /// Where the template was read from (the file name given to [`Self::parse`]).
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Every variable and image name the template reads.
    pub fn names(&self) -> Vec<String> {
        fn walk(nodes: &[Node], out: &mut Vec<String>) {
            for n in nodes {
                match n {
                    Node::Text(_) => {}
                    Node::Var(v) | Node::Image(v) => out.push(v.clone()),
                    Node::Section { name, body, .. } => {
                        out.push(name.clone());
                        walk(body, out);
                    }
                }
            }
        }
        let mut out = Vec::new();
        walk(&self.nodes, &mut out);
        out.sort();
        out.dedup();
        out
    }

    /// The variables the template inserts (`{{name}}`), not the blocks that test them.
    pub fn variables(&self) -> Vec<String> {
        self.inserted(false)
    }

    /// The images the template places (`{{image:name}}`).
    pub fn images(&self) -> Vec<String> {
        self.inserted(true)
    }

    fn inserted(&self, images: bool) -> Vec<String> {
        fn walk(nodes: &[Node], images: bool, out: &mut Vec<String>) {
            for n in nodes {
                match n {
                    Node::Var(v) if !images => out.push(v.clone()),
                    Node::Image(v) if images => out.push(v.clone()),
                    Node::Section { body, .. } => walk(body, images, out),
                    _ => {}
                }
            }
        }
        let mut out = Vec::new();
        walk(&self.nodes, images, &mut out);
        out.sort();
        out.dedup();
        out
    }

    /// Renders into message parts: runs of text joined, images where they stand.
    pub fn render(&self, vars: &dyn Variables) -> Vec<ContentPart> {
        let mut parts = Vec::new();
        let mut text = String::new();
        render_nodes(&self.nodes, vars, &mut text, &mut parts);
        flush(&mut text, &mut parts);
        // Blank lines left where blocks were dropped are squeezed, and the ends trimmed.
        for p in &mut parts {
            if let ContentPart::Text(t) = p {
                *t = squeeze_blank_lines(t);
            }
        }
        parts.retain(|p| !matches!(p, ContentPart::Text(t) if t.trim().is_empty()));
        parts
    }

    /// Renders a template without images into one string.
    pub fn render_text(&self, vars: &dyn Variables) -> String {
        self.render(vars)
            .into_iter()
            .filter_map(|p| match p {
                ContentPart::Text(t) => Some(t),
                ContentPart::Image { .. } => None,
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
}

fn is_set(vars: &dyn Variables, name: &str) -> bool {
    vars.text(name).is_some_and(|t| !t.trim().is_empty())
        || vars.image(name).is_some_and(|p| !p.is_empty())
}

fn render_nodes(
    nodes: &[Node],
    vars: &dyn Variables,
    text: &mut String,
    parts: &mut Vec<ContentPart>,
) {
    for n in nodes {
        match n {
            Node::Text(t) => text.push_str(t),
            Node::Var(v) => text.push_str(vars.text(v).unwrap_or_default().trim_end()),
            Node::Image(v) => {
                for part in vars.image(v).unwrap_or_default() {
                    match part {
                        ContentPart::Text(t) => text.push_str(&t),
                        image => {
                            flush(text, parts);
                            parts.push(image);
                        }
                    }
                }
            }
            Node::Section {
                name,
                inverted,
                body,
            } => {
                if is_set(vars, name) != *inverted {
                    render_nodes(body, vars, text, parts);
                }
            }
        }
    }
}

fn flush(text: &mut String, parts: &mut Vec<ContentPart>) {
    if !text.is_empty() {
        parts.push(ContentPart::Text(std::mem::take(text)));
    }
}

/// Removes the line of a block tag that stands alone on it (`{{#x}}`, `{{/x}}`, `{{^x}}`).
fn strip_standalone_tags(source: &str) -> String {
    let mut out = String::with_capacity(source.len());
    for line in source.split_inclusive('\n') {
        let t = line.trim();
        let standalone = t.starts_with("{{")
            && t.ends_with("}}")
            && t.matches("{{").count() == 1
            && matches!(t.as_bytes().get(2), Some(b'#' | b'/' | b'^'));
        if standalone {
            // The tag stays, its line does not.
            out.push_str(t);
        } else {
            out.push_str(line);
        }
    }
    out
}

fn squeeze_blank_lines(t: &str) -> String {
    let mut out = String::with_capacity(t.len());
    let mut blank = 0;
    for line in t.lines() {
        if line.trim().is_empty() {
            blank += 1;
            if blank > 1 {
                continue;
            }
        } else {
            blank = 0;
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out.trim_matches('\n').to_string() + "\n"
}

fn head(s: &str) -> String {
    s.chars().take(30).collect()
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;
    use crate::llm::ImageDetail;

    struct Vars(HashMap<&'static str, &'static str>);

    impl Variables for Vars {
        fn text(&self, name: &str) -> Option<String> {
            self.0.get(name).map(|s| s.to_string())
        }
        fn image(&self, name: &str) -> Option<Vec<ContentPart>> {
            (name == "map").then(|| {
                vec![ContentPart::Image {
                    png: vec![1, 2, 3],
                    detail: ImageDetail::Low,
                }]
            })
        }
    }

    #[test]
    fn variables_blocks_and_images() {
        let t = Template::parse(
            "Go: {{instruction}}\n{{#history}}\nSo far:\n{{history}}\n{{/history}}\n{{^history}}\nAt the start.\n{{/history}}\nMap:\n{{image:map}}\nEnd {{missing}}.\n",
            "t.txt",
        )
        .unwrap();
        let vars = Vars(HashMap::from([("instruction", "left"), ("history", "")]));
        let parts = t.render(&vars);
        assert_eq!(parts.len(), 3, "{parts:?}");
        assert_eq!(
            parts[0],
            ContentPart::Text("Go: left\nAt the start.\nMap:\n".into())
        );
        assert!(matches!(parts[1], ContentPart::Image { .. }));
        assert_eq!(parts[2], ContentPart::Text("End .\n".into()));
        let vars = Vars(HashMap::from([
            ("instruction", "left"),
            ("history", "a\nb"),
        ]));
        assert!(t
            .render_text(&vars)
            .starts_with("Go: left\nSo far:\na\nb\nMap:"));
        assert_eq!(
            t.names(),
            ["history", "instruction", "map", "missing"].map(String::from)
        );
        // A block tests a name; only `{{name}}` and `{{image:name}}` show one.
        assert_eq!(
            t.variables(),
            ["history", "instruction", "missing"].map(String::from)
        );
        assert_eq!(t.images(), ["map"].map(String::from));
        let tested_only = Template::parse("{{#map}}A map.{{/map}}", "t.txt").unwrap();
        assert!(tested_only.variables().is_empty() && tested_only.images().is_empty());
    }

    #[test]
    fn malformed_templates_name_the_file() {
        for (source, expected) in [
            ("{{#a}} x", "the block {{#a}} is never closed"),
            ("{{#a}} x {{/b}}", "{{/b}} closes the block {{#a}}"),
            ("x {{/a}}", "{{/a}} closes no block"),
            ("x {{a", "unclosed tag"),
            ("{{}}", "empty tag"),
        ] {
            let e = Template::parse(source, "user.txt").unwrap_err().to_string();
            assert!(
                e.contains("user.txt") && e.contains(expected),
                "{source}: {e}"
            );
        }
    }
}
