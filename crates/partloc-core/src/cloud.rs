//! Point clouds.

use crate::{Isometry3, Point3f, Vector3f};

/// A point cloud: positions plus optional per-point attributes.
///
/// Every attribute that is `Some` has exactly `points.len()` entries. A cloud is *organized*
/// when `height > 1`: then `width * height == points.len()` and point `(row, col)` is at index
/// `row * width + col` (raster order, as from a depth image). Invalid pixels of an organized
/// cloud are kept as NaN points so that the raster stays intact; [`PointCloud::is_finite`] tells
/// them apart.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Positions in metres.
    pub points: Vec<Point3f>,
    /// Unit normals, if known.
    pub normals: Option<Vec<Vector3f>>,
    /// 8-bit RGB colours, if known.
    pub colors: Option<Vec<[u8; 3]>>,
    /// Intensity, if known.
    pub intensity: Option<Vec<f32>>,
    /// Columns of an organized cloud; `points.len()` for an unorganized one.
    pub width: usize,
    /// Rows of an organized cloud; 1 for an unorganized one.
    pub height: usize,
    /// Position of the sensor that recorded the cloud, in the cloud's frame (metres), when the
    /// file records it (a PCD `VIEWPOINT` other than the default). Visibility and free-space
    /// reasoning need it; `None` means unknown, not the origin.
    pub sensor_origin: Option<nalgebra::Point3<f64>>,
}

impl PointCloud {
    /// An unorganized cloud of positions only.
    pub fn from_points(points: Vec<Point3f>) -> Self {
        let width = points.len();
        PointCloud {
            points,
            width,
            height: 1,
            ..Default::default()
        }
    }

    /// Number of points (valid or not).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the cloud holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// True for an organized (image-shaped) cloud.
    pub fn is_organized(&self) -> bool {
        self.height > 1
    }

    /// True when point `i` has finite coordinates.
    pub fn is_finite(&self, i: usize) -> bool {
        let p = &self.points[i];
        p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
    }

    /// Checks the attribute lengths and the organized shape.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.points.len();
        if let Some(v) = &self.normals
            && v.len() != n
        {
            return Err(format!("{} normals for {} points", v.len(), n));
        }
        if let Some(v) = &self.colors
            && v.len() != n
        {
            return Err(format!("{} colours for {} points", v.len(), n));
        }
        if let Some(v) = &self.intensity
            && v.len() != n
        {
            return Err(format!("{} intensities for {} points", v.len(), n));
        }
        if self.width * self.height != n {
            return Err(format!(
                "width {} x height {} != {} points",
                self.width, self.height, n
            ));
        }
        Ok(())
    }

    /// A new unorganized cloud with the points at `indices` (attributes follow).
    pub fn select(&self, indices: &[usize]) -> PointCloud {
        let points: Vec<Point3f> = indices.iter().map(|&i| self.points[i]).collect();
        let width = points.len();
        PointCloud {
            points,
            normals: self
                .normals
                .as_ref()
                .map(|v| indices.iter().map(|&i| v[i]).collect()),
            colors: self
                .colors
                .as_ref()
                .map(|v| indices.iter().map(|&i| v[i]).collect()),
            intensity: self
                .intensity
                .as_ref()
                .map(|v| indices.iter().map(|&i| v[i]).collect()),
            width,
            height: 1,
            sensor_origin: self.sensor_origin,
        }
    }

    /// A new unorganized cloud with the points for which `keep(i)` is true.
    pub fn filter_indices(&self, mut keep: impl FnMut(usize) -> bool) -> PointCloud {
        let idx: Vec<usize> = (0..self.len()).filter(|&i| keep(i)).collect();
        self.select(&idx)
    }

    /// Drops non-finite points (the result is unorganized).
    pub fn remove_non_finite(&self) -> PointCloud {
        self.filter_indices(|i| self.is_finite(i))
    }

    /// Applies `target_from_source` to points and normals in place.
    pub fn transform(&mut self, target_from_source: &Isometry3) {
        let m = target_from_source.to_homogeneous().cast::<f32>();
        let r = m.fixed_view::<3, 3>(0, 0).into_owned();
        let t = m.fixed_view::<3, 1>(0, 3).into_owned();
        for p in &mut self.points {
            *p = Point3f::from(r * p.coords + t);
        }
        if let Some(ns) = &mut self.normals {
            for n in ns {
                *n = r * *n;
            }
        }
        if let Some(o) = &mut self.sensor_origin {
            *o = target_from_source * *o;
        }
    }

    /// Returns a transformed copy.
    pub fn transformed(&self, target_from_source: &Isometry3) -> PointCloud {
        let mut c = self.clone();
        c.transform(target_from_source);
        c
    }

    /// Multiplies every coordinate by `factor` (unit conversion).
    pub fn scale(&mut self, factor: f32) {
        for p in &mut self.points {
            p.coords *= factor;
        }
        if let Some(o) = &mut self.sensor_origin {
            o.coords *= factor as f64;
        }
    }

    /// Axis-aligned bounds of the finite points, `None` when there is none.
    pub fn bounds(&self) -> Option<Aabb> {
        Aabb::from_points(self.points.iter())
    }

    /// Centroid of the finite points in double precision.
    pub fn centroid(&self) -> Option<nalgebra::Point3<f64>> {
        let mut s = nalgebra::Vector3::<f64>::zeros();
        let mut n = 0usize;
        for p in &self.points {
            if p.x.is_finite() && p.y.is_finite() && p.z.is_finite() {
                s += p.coords.cast::<f64>();
                n += 1;
            }
        }
        (n > 0).then(|| nalgebra::Point3::from(s / n as f64))
    }

    /// Appends another cloud; attributes present in only one of the two are dropped, and so is
    /// the sensor origin unless both share it.
    pub fn extend(&mut self, other: &PointCloud) {
        fn merge<T: Clone>(a: &mut Option<Vec<T>>, b: &Option<Vec<T>>) {
            match (a.as_mut(), b) {
                (Some(va), Some(vb)) => va.extend_from_slice(vb),
                _ => *a = None,
            }
        }
        if self.is_empty() {
            *self = other.clone();
            self.width = self.points.len();
            self.height = 1;
            return;
        }
        merge(&mut self.normals, &other.normals);
        merge(&mut self.colors, &other.colors);
        merge(&mut self.intensity, &other.intensity);
        if self.sensor_origin != other.sensor_origin {
            self.sensor_origin = None;
        }
        self.points.extend_from_slice(&other.points);
        self.width = self.points.len();
        self.height = 1;
    }
}

/// Axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Minimum corner.
    pub min: Point3f,
    /// Maximum corner.
    pub max: Point3f,
}

impl Aabb {
    /// Bounds of the finite points of an iterator, `None` when there is none.
    pub fn from_points<'a>(points: impl Iterator<Item = &'a Point3f>) -> Option<Aabb> {
        let mut min = Point3f::new(f32::INFINITY, f32::INFINITY, f32::INFINITY);
        let mut max = Point3f::new(f32::NEG_INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY);
        let mut any = false;
        for p in points {
            if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                continue;
            }
            any = true;
            for k in 0..3 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        any.then_some(Aabb { min, max })
    }

    /// Edge lengths.
    pub fn extent(&self) -> Vector3f {
        self.max - self.min
    }

    /// Length of the diagonal.
    pub fn diagonal(&self) -> f32 {
        self.extent().norm()
    }

    /// True when `p` lies inside or on the box.
    pub fn contains(&self, p: &Point3f) -> bool {
        (0..3).all(|k| p[k] >= self.min[k] && p[k] <= self.max[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn select_keeps_attributes_aligned() {
        let mut c = PointCloud::from_points(vec![
            Point3f::new(0.0, 0.0, 0.0),
            Point3f::new(1.0, 0.0, 0.0),
            Point3f::new(2.0, 0.0, 0.0),
        ]);
        c.colors = Some(vec![[1, 1, 1], [2, 2, 2], [3, 3, 3]]);
        let s = c.select(&[2, 0]);
        assert_eq!(s.points[0].x, 2.0);
        assert_eq!(s.colors.as_ref().unwrap()[0], [3, 3, 3]);
        assert!(s.validate().is_ok());
    }

    #[test]
    fn bounds_ignore_nan() {
        let c = PointCloud::from_points(vec![
            Point3f::new(f32::NAN, 0.0, 0.0),
            Point3f::new(1.0, 2.0, 3.0),
            Point3f::new(-1.0, 0.0, 5.0),
        ]);
        let b = c.bounds().unwrap();
        assert_eq!(b.min, Point3f::new(-1.0, 0.0, 3.0));
        assert_eq!(b.max, Point3f::new(1.0, 2.0, 5.0));
    }

    #[test]
    fn transform_round_trip() {
        let t = Isometry3::new(
            nalgebra::Vector3::new(0.1, -0.2, 0.3),
            nalgebra::Vector3::new(0.3, 0.2, -0.1),
        );
        let c = PointCloud::from_points(vec![Point3f::new(0.5, 0.25, -1.0)]);
        let back = c.transformed(&t).transformed(&t.inverse());
        assert!((back.points[0] - c.points[0]).norm() < 1e-6);
    }
}
