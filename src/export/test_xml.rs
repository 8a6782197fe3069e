//! A minimal XML reader for the exporters' tests (MJCF, URDF): elements, attributes, comments
//! and the `<?xml?>` declaration; fails on unbalanced or malformed tags. Test-only: the
//! exporters themselves only write XML.

/// One element.
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
}

impl Element {
    /// Attribute `key`.
    pub fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Children named `name`.
    pub fn all(&self, name: &str) -> std::vec::IntoIter<&Element> {
        let v: Vec<&Element> = self.children.iter().filter(|c| c.name == name).collect();
        v.into_iter()
    }

    /// The first child named `name`.
    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }
}

fn unescape(s: &str) -> Result<String, String> {
    let mut out = String::new();
    let mut rest = s;
    while let Some(p) = rest.find('&') {
        out.push_str(&rest[..p]);
        let end = rest[p..].find(';').ok_or("unterminated entity")? + p;
        let ent = &rest[p + 1..end];
        out.push(match ent {
            "amp" => '&',
            "lt" => '<',
            "gt" => '>',
            "quot" => '"',
            "apos" => '\'',
            _ if ent.starts_with("#x") => u32::from_str_radix(&ent[2..], 16)
                .ok()
                .and_then(char::from_u32)
                .ok_or("bad character reference")?,
            _ if ent.starts_with('#') => ent[1..]
                .parse::<u32>()
                .ok()
                .and_then(char::from_u32)
                .ok_or("bad character reference")?,
            _ => return Err(format!("unknown entity &{ent};")),
        });
        rest = &rest[end + 1..];
    }
    if rest.contains('<') {
        return Err("'<' in text or attribute".into());
    }
    out.push_str(rest);
    Ok(out)
}

/// Parses a document with one root element.
pub fn parse(doc: &str) -> Result<Element, String> {
    let mut stack: Vec<Element> = vec![Element {
        name: String::new(),
        attrs: vec![],
        children: vec![],
    }];
    let mut rest = doc;
    loop {
        let Some(p) = rest.find('<') else {
            unescape(rest)?;
            break;
        };
        unescape(&rest[..p])?;
        rest = &rest[p..];
        if let Some(r) = rest.strip_prefix("<!--") {
            let end = r.find("-->").ok_or("unterminated comment")?;
            if r[..end].contains("--") {
                return Err("'--' inside a comment".into());
            }
            rest = &r[end + 3..];
        } else if let Some(r) = rest.strip_prefix("<?") {
            let end = r.find("?>").ok_or("unterminated declaration")?;
            rest = &r[end + 2..];
        } else if let Some(r) = rest.strip_prefix("</") {
            let end = r.find('>').ok_or("unterminated end tag")?;
            let name = r[..end].trim();
            let done = stack.pop().ok_or("end tag without start")?;
            if done.name != name || stack.is_empty() {
                return Err(format!("</{name}> closes <{}>", done.name));
            }
            stack.last_mut().ok_or("no parent")?.children.push(done);
            rest = &r[end + 1..];
        } else {
            let r = &rest[1..];
            let end = r.find('>').ok_or("unterminated tag")?;
            let (body, selfclose) = match r[..end].strip_suffix('/') {
                Some(b) => (b, true),
                None => (&r[..end], false),
            };
            let body = body.trim_end();
            let name_end = body.find(|c: char| c.is_whitespace()).unwrap_or(body.len());
            let name = &body[..name_end];
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_alphanumeric() || "_:-.".contains(c))
            {
                return Err(format!("bad element name {name:?}"));
            }
            let mut attrs = Vec::new();
            let mut a = body[name_end..].trim_start();
            while !a.is_empty() {
                let eq = a.find('=').ok_or("attribute without value")?;
                let key = a[..eq].trim().to_string();
                let v = a[eq + 1..].trim_start();
                let q = v.chars().next().ok_or("missing quote")?;
                if q != '"' && q != '\'' {
                    return Err("unquoted attribute".into());
                }
                let close = v[1..].find(q).ok_or("unterminated attribute")? + 1;
                if attrs.iter().any(|(k, _): &(String, String)| *k == key) {
                    return Err(format!("duplicate attribute {key}"));
                }
                attrs.push((key, unescape(&v[1..close])?));
                a = v[close + 1..].trim_start();
            }
            let el = Element {
                name: name.to_string(),
                attrs,
                children: vec![],
            };
            if selfclose {
                stack.last_mut().ok_or("no parent")?.children.push(el);
            } else {
                stack.push(el);
            }
            rest = &r[end + 1..];
        }
    }
    if stack.len() != 1 {
        return Err(format!("<{}> is never closed", stack[stack.len() - 1].name));
    }
    let mut root = stack.pop().ok_or("empty")?;
    if root.children.len() != 1 {
        return Err(format!("{} root elements", root.children.len()));
    }
    root.children.pop().ok_or_else(|| "no root".to_string())
}
