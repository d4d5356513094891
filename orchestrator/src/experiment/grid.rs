//! The grid engine of experiment files, independent of what a section means: fixed keys and
//! axes (lists, ranges and linked values), their expansion into points in file order, `--set`
//! overrides, and errors that name the file, the key and its line. The known keys of a section are the
//! fields of the serde type it is read into ([`fields_of`]), never a list kept beside it.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use anyhow::bail;
use serde::{Deserialize, Serialize};
use toml::{Spanned, Value};

/// A grid axis: a key and its values. An axis of linked values (`scale = [{ scale = "10x3",
/// population = 60 }, ...]`) sets the other keys of each table with its own: they vary
/// together, as one axis. A list in a linked value is an axis of its own within it
/// (`{ scale = "100x20", method = ["greedy", "rl-greedy"] }`).
pub(super) struct Axis {
    key: String,
    values: Vec<Value>,
    line: usize,
    /// The keys each value sets beside the axis's own, for an axis of linked values.
    linked: Option<Vec<String>>,
}

impl Axis {
    fn keys(&self) -> impl Iterator<Item = &String> {
        std::iter::once(&self.key).chain(self.linked.iter().flatten())
    }

    /// The settings, lists of (key, value) pairs, one of its values stands for: one for a
    /// plain value, every combination of its lists for a linked one.
    fn settings(&self, value: &Value) -> Vec<Vec<(String, Value)>> {
        let (Some(linked), Value::Table(t)) = (&self.linked, value) else {
            return vec![vec![(self.key.clone(), value.clone())]];
        };
        let mut out = vec![vec![(self.key.clone(), t[&self.key].clone())]];
        for k in linked {
            let choices = match &t[k] {
                Value::Array(items) => items.clone(),
                v => vec![v.clone()],
            };
            out = out
                .into_iter()
                .flat_map(|s| {
                    choices.iter().map(move |v| {
                        let mut s = s.clone();
                        s.push((k.clone(), v.clone()));
                        s
                    })
                })
                .collect();
        }
        out
    }
}

/// A section's fixed keys and axes, with their lines.
pub(super) struct Section {
    pub name: &'static str,
    pub fixed: Vec<(String, Value, usize)>,
    pub axes: Vec<Axis>,
}

/// One point: every key of the section with its value and line.
pub(super) type Point = Vec<(String, Value, usize)>;

impl Section {
    /// Every combination of the axes (the first axis outermost), over the fixed keys.
    pub fn points(&self) -> Vec<Point> {
        let mut points: Vec<Point> = vec![self.fixed.clone()];
        for axis in &self.axes {
            points = points
                .into_iter()
                .flat_map(|p| {
                    axis.values.iter().flat_map(move |v| {
                        let p = p.clone();
                        axis.settings(v).into_iter().map(move |set| {
                            let mut q = p.clone();
                            q.extend(set.into_iter().map(|(k, v)| (k, v, axis.line)));
                            q
                        })
                    })
                })
                .collect();
        }
        points
    }

    pub fn line_of(&self, key: &str) -> Option<usize> {
        self.fixed
            .iter()
            .map(|(k, _, l)| (k, *l))
            .chain(
                self.axes
                    .iter()
                    .flat_map(|a| a.keys().map(move |k| (k, a.line))),
            )
            .find(|(k, _)| *k == key)
            .map(|(_, l)| l)
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The sections' keys with their spans, and the grids' keys with theirs.
#[derive(Deserialize)]
pub(super) struct Spans {
    #[serde(default)]
    pub train: Option<BTreeMap<String, Spanned<Value>>>,
    #[serde(default)]
    pub solve: Option<BTreeMap<String, Spanned<Value>>>,
}

#[derive(Deserialize)]
pub(super) struct GridSpans {
    #[serde(default)]
    pub train: Option<GridHolder>,
    #[serde(default)]
    pub solve: Option<GridHolder>,
}

#[derive(Deserialize)]
pub(super) struct GridHolder {
    #[serde(default)]
    grid: BTreeMap<String, Spanned<Value>>,
}

/// The most jobs one grid may expand to.
const MAX_POINTS: usize = 1_000_000;

/// `--set SECTION.KEY=VALUE` or `--set SECTION.grid.KEY=VALUE`: a key of `[train]` or
/// `[solve]` replaced, or added, before the file is checked (the manifest records it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Override {
    pub section: String,
    /// Whether it sets a grid axis.
    pub grid: bool,
    pub key: String,
    pub value: Value,
}

impl std::str::FromStr for Override {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (path, value) = s
            .split_once('=')
            .ok_or_else(|| format!("`{s}`: expected SECTION.KEY=VALUE"))?;
        let parts: Vec<&str> = path.trim().split('.').collect();
        let (section, grid, key) = match parts[..] {
            [section, key] => (section, false, key),
            [section, "grid", key] => (section, true, key),
            _ => {
                return Err(format!(
                    "`{path}`: expected train.KEY, train.grid.KEY, solve.KEY or solve.grid.KEY"
                ));
            }
        };
        if !["train", "solve"].contains(&section) {
            return Err(format!(
                "`{path}`: only [train] and [solve] keys can be set"
            ));
        }
        // A TOML value; a bare word is a string (`--set solve.p_mode=constant`).
        let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| Value::String(value.trim().to_string()));
        Ok(Override {
            section: section.into(),
            grid,
            key: key.into(),
            value,
        })
    }
}

/// The line number of a key given by `--set`.
pub(super) const SET_LINE: usize = 0;

pub(super) struct Reader<'a> {
    pub path: &'a Path,
    pub text: &'a str,
    pub overrides: &'a [Override],
}

impl Reader<'_> {
    pub fn fail(&self, line: usize, key: &str, why: impl std::fmt::Display) -> anyhow::Error {
        if line == SET_LINE {
            anyhow::anyhow!("{}: --set: key `{key}`: {why}", self.path.display())
        } else {
            anyhow::anyhow!("{}: line {line}: key `{key}`: {why}", self.path.display())
        }
    }

    pub fn line(&self, span: std::ops::Range<usize>) -> usize {
        line_of(self.text, span.start)
    }

    /// The values of an axis: a list, or a range table `{ from, to, step }`.
    fn axis_values(&self, key: &str, value: &Value, line: usize) -> anyhow::Result<Vec<Value>> {
        match value {
            Value::Array(items) if items.is_empty() => {
                Err(self.fail(line, key, "an empty list gives no jobs"))
            }
            Value::Array(items) => Ok(items.clone()),
            Value::Table(t) => {
                let unknown: Vec<&String> = t
                    .keys()
                    .filter(|k| !["from", "to", "step"].contains(&k.as_str()))
                    .collect();
                if !unknown.is_empty() || !t.contains_key("from") || !t.contains_key("to") {
                    return Err(self.fail(
                        line,
                        key,
                        "a range is written { from = A, to = B } or { from = A, to = B, step = S }",
                    ));
                }
                let ints = t.values().all(|v| v.is_integer());
                let num = |k: &str| -> anyhow::Result<Option<f64>> {
                    match t.get(k) {
                        None => Ok(None),
                        Some(Value::Integer(i)) => Ok(Some(*i as f64)),
                        Some(Value::Float(f)) => Ok(Some(*f)),
                        Some(other) => Err(self.fail(
                            line,
                            &format!("{key}.{k}"),
                            format!("`{other}` is not a number"),
                        )),
                    }
                };
                let (from, to) = (num("from")?.unwrap(), num("to")?.unwrap());
                let step = num("step")?.unwrap_or(1.0);
                if !(step > 0.0 && step.is_finite() && from <= to) {
                    return Err(self.fail(
                        line,
                        key,
                        "a range needs from <= to and a positive step",
                    ));
                }
                let n = ((to - from) / step + 1e-9).floor() as usize + 1;
                if n > MAX_POINTS {
                    return Err(self.fail(line, key, format!("a range of {n} values is too long")));
                }
                Ok((0..n)
                    .map(|i| {
                        let x = from + step * i as f64;
                        if ints {
                            Value::Integer(x.round() as i64)
                        } else {
                            Value::Float(x)
                        }
                    })
                    .collect())
            }
            other => Ok(vec![other.clone()]),
        }
    }

    pub fn section(
        &self,
        name: &'static str,
        keys: Option<BTreeMap<String, Spanned<Value>>>,
        grid: Option<GridHolder>,
        allowed: &[&str],
    ) -> anyhow::Result<Option<Section>> {
        let mine: Vec<&Override> = self
            .overrides
            .iter()
            .filter(|o| o.section == name)
            .collect();
        let keys = match keys {
            Some(k) => k,
            None if mine.is_empty() => return Ok(None),
            None => BTreeMap::new(),
        };
        let mut fixed = Vec::new();
        for (k, v) in keys {
            if k == "grid" {
                continue;
            }
            let line = self.line(v.span());
            if !allowed.contains(&k.as_str()) {
                return Err(self.fail(
                    line,
                    &format!("{name}.{k}"),
                    format!("unknown key (known: {}, grid)", allowed.join(", ")),
                ));
            }
            fixed.push((k, v.into_inner(), line));
        }
        let mut axes = Vec::new();
        for (k, v) in grid.map(|g| g.grid).unwrap_or_default() {
            let line = self.line(v.span());
            let full = format!("{name}.grid.{k}");
            if !allowed.contains(&k.as_str()) || k == "base" {
                return Err(self.fail(
                    line,
                    &full,
                    format!("unknown key (known: {})", allowed.join(", ")),
                ));
            }
            if fixed.iter().any(|(f, ..)| *f == k) {
                return Err(self.fail(
                    line,
                    &full,
                    format!("`{k}` is also given as a fixed value in [{name}]"),
                ));
            }
            let values = self.axis_values(&full, v.get_ref(), line)?;
            axes.push(Axis {
                key: k,
                values,
                line,
                linked: None,
            });
        }
        for o in mine {
            let full = if o.grid {
                format!("{name}.grid.{}", o.key)
            } else {
                format!("{name}.{}", o.key)
            };
            if !allowed.contains(&o.key.as_str()) || (o.grid && o.key == "base") {
                return Err(self.fail(
                    SET_LINE,
                    &full,
                    format!("unknown key (known: {})", allowed.join(", ")),
                ));
            }
            // The key leaves wherever it was, fixed or axis, and takes its new place.
            fixed.retain(|(k, ..)| *k != o.key);
            let at = axes.iter().position(|a| a.key == o.key);
            let line = at.map_or(usize::MAX, |i| axes[i].line);
            axes.retain(|a| a.key != o.key);
            if o.grid {
                let values = self.axis_values(&full, &o.value, SET_LINE)?;
                // In the place of the axis it replaces, else the innermost loop.
                axes.push(Axis {
                    key: o.key.clone(),
                    values,
                    line,
                    linked: None,
                });
            } else {
                fixed.push((o.key.clone(), o.value.clone(), SET_LINE));
            }
        }
        let linked: Vec<Option<Vec<String>>> = axes
            .iter()
            .map(|a| self.linked_keys(name, a, allowed))
            .collect::<anyhow::Result<_>>()?;
        for (i, (axis, keys)) in axes.iter().zip(&linked).enumerate() {
            for k in keys.iter().flatten() {
                let other_axis = axes.iter().zip(&linked).enumerate().any(|(j, (a, l))| {
                    j != i && (a.key == *k || l.iter().flatten().any(|l| l == k))
                });
                if other_axis || fixed.iter().any(|(f, ..)| f == k) {
                    return Err(self.fail(
                        axis.line,
                        &format!("{name}.grid.{}", axis.key),
                        format!("`{k}` is set by its linked values and elsewhere in [{name}]"),
                    ));
                }
            }
        }
        for (axis, keys) in axes.iter_mut().zip(linked) {
            axis.linked = keys;
        }
        // Axes in the file's order: the first is the outermost loop.
        axes.sort_by_key(|a| a.line);
        let n: usize = axes.iter().map(|a| a.values.len()).product();
        if n > MAX_POINTS {
            bail!(
                "{}: [{name}.grid] expands to {n} points, more than {MAX_POINTS}",
                self.path.display()
            );
        }
        Ok(Some(Section { name, fixed, axes }))
    }

    /// The keys an axis of linked values sets beside its own: every value a table that holds
    /// the axis's key (not a list) and the same known keys as the others. None for a plain
    /// axis.
    fn linked_keys(
        &self,
        name: &str,
        axis: &Axis,
        allowed: &[&str],
    ) -> anyhow::Result<Option<Vec<String>>> {
        if !axis.values.iter().any(Value::is_table) {
            return Ok(None);
        }
        let full = format!("{name}.grid.{}", axis.key);
        let Some(first) = axis.values[0].as_table() else {
            return Err(self.fail(axis.line, &full, "either every value is a table or none"));
        };
        let keys: Vec<String> = first.keys().filter(|k| **k != axis.key).cloned().collect();
        for v in &axis.values {
            let Some(t) = v.as_table() else {
                return Err(self.fail(axis.line, &full, "either every value is a table or none"));
            };
            if t.get(&axis.key).is_none_or(Value::is_array) {
                return Err(self.fail(
                    axis.line,
                    &full,
                    format!(
                        "each linked value sets `{}` itself, to one value: {v}",
                        axis.key
                    ),
                ));
            }
            if let Some(k) = t.keys().find(|k| !allowed.contains(&k.as_str())) {
                return Err(self.fail(
                    axis.line,
                    &format!("{full}.{k}"),
                    format!("unknown key (known: {})", allowed.join(", ")),
                ));
            }
            if t.len() != keys.len() + 1 || keys.iter().any(|k| !t.contains_key(k)) {
                return Err(self.fail(
                    axis.line,
                    &full,
                    format!("every linked value sets the same keys: {v}"),
                ));
            }
        }
        Ok(Some(keys))
    }

    /// A point's keys as a table.
    pub fn table(point: &Point) -> toml::Table {
        point
            .iter()
            .map(|(k, v, _)| (k.clone(), v.clone()))
            .collect()
    }

    /// The point's typed form; a bad value names its key and line.
    pub fn typed<T: serde::de::DeserializeOwned>(
        &self,
        section: &Section,
        point: &Point,
    ) -> anyhow::Result<T> {
        serde_path_to_error::deserialize(Value::Table(Self::table(point))).map_err(|e| {
            let key = e.path().to_string();
            let top = key.split('.').next().unwrap_or(&key).to_string();
            let line = section.line_of(&top).unwrap_or(0);
            self.fail(line, &format!("{}.{key}", section.name), e.inner())
        })
    }
}

/// A readable id of a point: its axis values.
pub(super) fn point_id(section: &Section, point: &Point) -> String {
    let axes: HashSet<&str> = section
        .axes
        .iter()
        .flat_map(Axis::keys)
        .map(String::as_str)
        .collect();
    let parts: Vec<String> = point
        .iter()
        .filter(|(k, ..)| axes.contains(k.as_str()))
        .map(|(k, v, _)| {
            let v = match v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            format!("{k}={v}")
        })
        .collect();
    if parts.is_empty() {
        "default".into()
    } else {
        parts.join(",")
    }
}

/// A path written in an experiment file: as given (relative to the working directory).
pub(super) fn path_value(v: &Value) -> Option<PathBuf> {
    v.as_str().map(PathBuf::from)
}

/// The field names of a serde struct: the keys its `Deserialize` accepts. Read from the
/// derived implementation itself, which hands them to the deserializer.
pub fn fields_of<T: serde::de::DeserializeOwned>() -> &'static [&'static str] {
    let mut fields: &'static [&'static str] = &[];
    let _ = T::deserialize(FieldProbe(&mut fields));
    fields
}

/// A deserializer that records the fields a struct asks for, then stops.
struct FieldProbe<'a>(&'a mut &'static [&'static str]);

#[derive(Debug)]
struct Probed;

impl std::fmt::Display for Probed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("probed")
    }
}

impl std::error::Error for Probed {}

impl serde::de::Error for Probed {
    fn custom<T: std::fmt::Display>(_: T) -> Self {
        Probed
    }
}

impl<'de> serde::Deserializer<'de> for FieldProbe<'_> {
    type Error = Probed;

    fn deserialize_any<V: serde::de::Visitor<'de>>(self, _: V) -> Result<V::Value, Probed> {
        Err(Probed)
    }

    fn deserialize_struct<V: serde::de::Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        _visitor: V,
    ) -> Result<V::Value, Probed> {
        *self.0 = fields;
        Err(Probed)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
        ignored_any
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fields_of_a_struct_come_from_its_deserialize() {
        #[derive(Deserialize)]
        #[allow(dead_code)]
        struct Keys {
            alpha: u32,
            #[serde(default)]
            beta: Option<String>,
        }
        assert_eq!(fields_of::<Keys>(), ["alpha", "beta"]);
    }
}
