//! Observation parts from topics other than the joint states: a `nav_msgs/Odometry` pose and
//! twist (a floating base, such as a legged robot's), and a `sensor_msgs/Imu`. They follow the
//! joint positions and velocities in the observation, odometry first, each in the order the
//! description lists its fields. A quaternion comes as w, x, y, z, as MuJoCo orders it.
//!
//! A period's observation takes each sensor's latest sample, which must have come within the
//! joint-state timeout: a robot whose base pose is unknown is not observed, and the watchdog
//! sends the safe command.

use serde::{Deserialize, Serialize};
use wgail_msgs::geometry_msgs::{Quaternion, Vector3};
use wgail_msgs::nav_msgs::Odometry;
use wgail_msgs::sensor_msgs::Imu;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OdometryField {
    /// x, y, z of the pose.
    Position,
    /// The height alone (Gymnasium's walkers leave out x and y).
    Z,
    /// The pose's orientation, w, x, y, z.
    Orientation,
    /// The twist's linear velocity, x, y, z.
    LinearVelocity,
    /// The twist's angular velocity, x, y, z.
    AngularVelocity,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImuField {
    /// w, x, y, z.
    Orientation,
    AngularVelocity,
    LinearAcceleration,
}

/// A topic, and the fields of its messages that enter the observation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorPart<Field> {
    pub topic: String,
    pub fields: Vec<Field>,
}

fn quaternion(q: &Quaternion) -> [f64; 4] {
    [q.w, q.x, q.y, q.z]
}

fn vector(v: &Vector3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

const XYZ: [&str; 3] = ["x", "y", "z"];
const WXYZ: [&str; 4] = ["qw", "qx", "qy", "qz"];

impl OdometryField {
    fn labels(self) -> Vec<String> {
        let with = |what: &str, axes: &[&str]| axes.iter().map(|a| format!("odom:{what}{a}")).collect();
        match self {
            OdometryField::Position => with("", &XYZ),
            OdometryField::Z => vec!["odom:z".into()],
            OdometryField::Orientation => with("", &WXYZ),
            OdometryField::LinearVelocity => with("v", &XYZ),
            OdometryField::AngularVelocity => with("w", &XYZ),
        }
    }

    fn values(self, odometry: &Odometry) -> Vec<f64> {
        let (pose, twist) = (&odometry.pose.pose, &odometry.twist.twist);
        let p = &pose.position;
        match self {
            OdometryField::Position => vec![p.x, p.y, p.z],
            OdometryField::Z => vec![p.z],
            OdometryField::Orientation => quaternion(&pose.orientation).to_vec(),
            OdometryField::LinearVelocity => vector(&twist.linear).to_vec(),
            OdometryField::AngularVelocity => vector(&twist.angular).to_vec(),
        }
    }
}

impl ImuField {
    fn labels(self) -> Vec<String> {
        let with = |what: &str, axes: &[&str]| axes.iter().map(|a| format!("imu:{what}{a}")).collect();
        match self {
            ImuField::Orientation => with("", &WXYZ),
            ImuField::AngularVelocity => with("w", &XYZ),
            ImuField::LinearAcceleration => with("a", &XYZ),
        }
    }

    fn values(self, imu: &Imu) -> Vec<f64> {
        match self {
            ImuField::Orientation => quaternion(&imu.orientation).to_vec(),
            ImuField::AngularVelocity => vector(&imu.angular_velocity).to_vec(),
            ImuField::LinearAcceleration => vector(&imu.linear_acceleration).to_vec(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensorError {
    #[error("{topic}: {field} {value} is not a finite number")]
    NotFinite { topic: String, field: String, value: f64 },
    #[error("no sample on {topic} within {timeout_s} s")]
    Stale { topic: String, timeout_s: f64 },
}

/// One sensor's latest values and when they came (the adapter's clock).
#[derive(Debug, Clone)]
struct Latest {
    values: Vec<f64>,
    received_at: f64,
}

#[derive(Debug, Clone)]
struct Sensor {
    topic: String,
    labels: Vec<String>,
    latest: Option<Latest>,
}

impl Sensor {
    fn new(topic: &str, labels: Vec<String>) -> Self {
        Sensor { topic: topic.to_owned(), labels, latest: None }
    }

    fn take(&mut self, values: Vec<f64>, now: f64) -> Result<(), SensorError> {
        if let Some((label, &value)) = self.labels.iter().zip(&values).find(|(_, v)| !v.is_finite()) {
            return Err(SensorError::NotFinite { topic: self.topic.clone(), field: label.clone(), value });
        }
        self.latest = Some(Latest { values, received_at: now });
        Ok(())
    }

    fn fresh(&self, now: f64, timeout_s: f64) -> Result<&[f64], SensorError> {
        match &self.latest {
            Some(latest) if now - latest.received_at <= timeout_s => Ok(&latest.values),
            _ => Err(SensorError::Stale { topic: self.topic.clone(), timeout_s }),
        }
    }
}

/// The described sensors, and their latest samples.
#[derive(Debug, Clone)]
pub struct Sensors {
    odometry: Option<(Vec<OdometryField>, Sensor)>,
    imu: Option<(Vec<ImuField>, Sensor)>,
}

impl Sensors {
    pub fn new(odometry: Option<&SensorPart<OdometryField>>, imu: Option<&SensorPart<ImuField>>) -> Self {
        fn described<Field: Copy>(
            part: &SensorPart<Field>,
            labels: impl Fn(Field) -> Vec<String>,
        ) -> (Vec<Field>, Sensor) {
            let labels = part.fields.iter().flat_map(|&f| labels(f)).collect();
            (part.fields.clone(), Sensor::new(&part.topic, labels))
        }
        Sensors {
            odometry: odometry.map(|part| described(part, OdometryField::labels)),
            imu: imu.map(|part| described(part, ImuField::labels)),
        }
    }

    fn each(&self) -> impl Iterator<Item = &Sensor> {
        self.odometry.iter().map(|(_, s)| s).chain(self.imu.iter().map(|(_, s)| s))
    }

    /// One label per value, in observation order.
    pub fn names(&self) -> Vec<String> {
        self.each().flat_map(|s| s.labels.iter().cloned()).collect()
    }

    pub fn odometry(&mut self, message: &Odometry, now: f64) -> Result<(), SensorError> {
        let Some((fields, sensor)) = &mut self.odometry else { return Ok(()) };
        sensor.take(fields.iter().flat_map(|f| f.values(message)).collect(), now)
    }

    pub fn imu(&mut self, message: &Imu, now: f64) -> Result<(), SensorError> {
        let Some((fields, sensor)) = &mut self.imu else { return Ok(()) };
        sensor.take(fields.iter().flat_map(|f| f.values(message)).collect(), now)
    }

    /// Every sensor's latest values at `now`, each come within `timeout_s`.
    pub fn values(&self, now: f64, timeout_s: f64) -> Result<Vec<f64>, SensorError> {
        let mut values = Vec::new();
        for sensor in self.each() {
            values.extend_from_slice(sensor.fresh(now, timeout_s)?);
        }
        Ok(values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wgail_msgs::geometry_msgs::Point;

    fn odometry(z: f64) -> Odometry {
        let mut message = Odometry::default();
        message.pose.pose.position = Point { x: 1.0, y: 2.0, z };
        message.pose.pose.orientation = Quaternion { x: 0.1, y: 0.2, z: 0.3, w: 0.9 };
        message.twist.twist.linear = Vector3 { x: 0.5, y: 0.0, z: -0.5 };
        message.twist.twist.angular = Vector3 { x: 0.0, y: 0.25, z: 0.0 };
        message
    }

    fn sensors() -> Sensors {
        use OdometryField::*;
        let odometry = SensorPart { topic: "/odom".into(), fields: vec![Z, Orientation, LinearVelocity] };
        let imu = SensorPart { topic: "/imu".into(), fields: vec![ImuField::AngularVelocity] };
        Sensors::new(Some(&odometry), Some(&imu))
    }

    #[test]
    fn the_described_fields_follow_in_order_with_a_quaternion_as_w_x_y_z() {
        let mut sensors = sensors();
        let names = sensors.names();
        assert_eq!(
            names,
            ["odom:z", "odom:qw", "odom:qx", "odom:qy", "odom:qz", "odom:vx", "odom:vy", "odom:vz"]
                .iter()
                .chain(&["imu:wx", "imu:wy", "imu:wz"])
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
        );
        sensors.odometry(&odometry(0.75), 1.0).unwrap();
        let imu = Imu { angular_velocity: Vector3 { x: 3.0, y: 2.0, z: 1.0 }, ..Default::default() };
        sensors.imu(&imu, 1.0).unwrap();
        assert_eq!(sensors.values(1.1, 0.2).unwrap(), [0.75, 0.9, 0.1, 0.2, 0.3, 0.5, 0.0, -0.5, 3.0, 2.0, 1.0]);
        assert_eq!(sensors.values(1.1, 0.2).unwrap().len(), names.len());
    }

    #[test]
    fn a_missing_stale_or_broken_sample_is_an_error_that_names_the_topic() {
        let mut sensors = sensors();
        assert_eq!(sensors.values(0.0, 0.2).unwrap_err().to_string(), "no sample on /odom within 0.2 s");
        sensors.odometry(&odometry(0.75), 1.0).unwrap();
        sensors.imu(&Imu::default(), 1.0).unwrap();
        assert!(sensors.values(1.2, 0.2).is_ok());
        assert_eq!(sensors.values(1.3, 0.2).unwrap_err().to_string(), "no sample on /odom within 0.2 s");
        let err = sensors.odometry(&odometry(f64::NAN), 1.3).unwrap_err();
        assert_eq!(err.to_string(), "/odom: odom:z NaN is not a finite number");
        // The broken sample changed nothing: the last good one is still too old.
        assert!(sensors.values(1.3, 0.2).is_err());
    }
}
