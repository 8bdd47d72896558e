//! A small XML reader for the export tests: elements, attributes, text (enough for
//! .vtp, .vtu, .pvd and .xdmf), strict about well-formedness.

#[derive(Debug, Default)]
pub(super) struct Node {
    pub(super) name: String,
    pub(super) attrs: Vec<(String, String)>,
    pub(super) text: String,
    children: Vec<Node>,
}

impl Node {
    pub(super) fn attr(&self, name: &str) -> &str {
        let found: Vec<&String> = self
            .attrs
            .iter()
            .filter(|(k, _)| k == name)
            .map(|(_, v)| v)
            .collect();
        assert_eq!(found.len(), 1, "<{}>: attribute {name}", self.name);
        found[0]
    }

    pub(super) fn all(&self, name: &str) -> Vec<&Node> {
        self.children.iter().filter(|c| c.name == name).collect()
    }

    pub(super) fn one(&self, name: &str) -> &Node {
        let c = self.all(name);
        assert_eq!(c.len(), 1, "<{}>: children <{name}>", self.name);
        c[0]
    }

    /// The child DataArray called `name`.
    pub(super) fn array(&self, name: &str) -> &Node {
        let c: Vec<&Node> = self
            .all("DataArray")
            .into_iter()
            .filter(|a| a.attr("Name") == name)
            .collect();
        assert_eq!(c.len(), 1, "<{}>: DataArray {name}", self.name);
        assert_eq!(c[0].attr("format"), "ascii");
        c[0]
    }

    pub(super) fn numbers<T: std::str::FromStr>(&self) -> Vec<T>
    where
        T::Err: std::fmt::Debug,
    {
        self.text
            .split_whitespace()
            .map(|s| s.parse().unwrap_or_else(|e| panic!("{s:?}: {e:?}")))
            .collect()
    }
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

fn parse_tag(inner: &str) -> Node {
    let inner = inner.trim();
    let end = inner.find(char::is_whitespace).unwrap_or(inner.len());
    let mut node = Node {
        name: inner[..end].to_string(),
        ..Default::default()
    };
    let mut rest = inner[end..].trim_start();
    while !rest.is_empty() {
        let eq = rest.find('=').expect("attribute without =");
        let key = rest[..eq].trim().to_string();
        let after = rest[eq + 1..].trim_start();
        let body = after.strip_prefix('"').expect("attribute value not quoted");
        let close = body.find('"').expect("unterminated attribute value");
        assert!(!body[..close].contains('<'), "raw < in an attribute");
        node.attrs.push((key, unescape(&body[..close])));
        rest = body[close + 1..].trim_start();
    }
    node
}

/// The root element of an XML document; panics unless it is well formed.
pub(super) fn parse_xml(src: &str) -> Node {
    let mut rest = src;
    let mut stack = vec![Node::default()];
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("<?") {
            rest = &r[r.find("?>").expect("unterminated <?") + 2..];
        } else if let Some(r) = rest.strip_prefix("<!--") {
            let e = r.find("-->").expect("unterminated comment");
            assert!(!r[..e].contains("--"), "-- inside a comment");
            rest = &r[e + 3..];
        } else if let Some(r) = rest.strip_prefix("</") {
            let e = r.find('>').unwrap();
            let node = stack.pop().unwrap();
            assert_eq!(node.name, r[..e].trim(), "mismatched closing tag");
            stack
                .last_mut()
                .expect("closing tag at the top")
                .children
                .push(node);
            rest = &r[e + 1..];
        } else if let Some(r) = rest.strip_prefix('<') {
            let e = r.find('>').unwrap();
            let (inner, closed) = match r[..e].strip_suffix('/') {
                Some(i) => (i, true),
                None => (&r[..e], false),
            };
            let node = parse_tag(inner);
            if closed {
                stack.last_mut().unwrap().children.push(node);
            } else {
                stack.push(node);
            }
            rest = &r[e + 1..];
        } else {
            let e = rest.find('<').unwrap_or(rest.len());
            assert!(!rest[..e].contains('&'), "entity in text");
            stack.last_mut().unwrap().text.push_str(&rest[..e]);
            rest = &rest[e..];
        }
    }
    assert_eq!(
        stack.len(),
        1,
        "unclosed element <{}>",
        stack.last().unwrap().name
    );
    let mut doc = stack.pop().unwrap();
    assert!(doc.text.trim().is_empty(), "text outside the root element");
    assert_eq!(doc.children.len(), 1, "one root element");
    doc.children.pop().unwrap()
}
