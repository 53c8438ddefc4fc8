//! The zenoh key expressions iceoryx2's link carrier (0.10) moves a
//! service's samples on: `iox2/v1/channel/<service hash>/<type
//! fingerprint>`, the hash iceoryx2's own of the service's name and
//! messaging pattern. The two-host link's access control names them, so a
//! host accepts from the other only the services the other's roles publish.

use iceoryx2::prelude::*;
use iceoryx2::service::messaging_pattern::MessagingPattern;
use iceoryx2::service::service_hash::ServiceHash;

/// The key expressions (any type fingerprint) carrying service `name`'s
/// samples and its notifications (`event_name`, its event service).
pub fn channel_keys(name: &str, event_name: &str) -> Result<[String; 2], String> {
    let key = |service: &str, pattern| -> Result<String, String> {
        let service_name = ServiceName::new(service)
            .map_err(|e| format!("{service:?} is no service name: {e:?}"))?;
        let hash = ServiceHash::new::<
            <ipc::Service as iceoryx2::service::Service>::ServiceNameHasher,
        >(&service_name, pattern);
        Ok(format!("iox2/v1/channel/{}/*", hash.as_str()))
    };
    Ok([
        key(name, MessagingPattern::PublishSubscribe)?,
        key(event_name, MessagingPattern::Event)?,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_service_has_its_own_keys_for_samples_and_notifications() {
        let [data, event] = channel_keys("teleop/tick", "teleop/tick/event").expect("keys");
        assert!(
            data.starts_with("iox2/v1/channel/") && data.ends_with("/*"),
            "{data}"
        );
        assert_ne!(data, event);
        let [other, _] = channel_keys("teleop/command", "teleop/command/event").expect("keys");
        assert_ne!(data, other);
        // Stable: the same name gives the same key on both hosts.
        assert_eq!(
            channel_keys("teleop/tick", "teleop/tick/event").expect("keys")[0],
            data
        );
        // Key expressions may not hold zenoh's special characters.
        assert!(
            !data["iox2/v1/channel/".len()..data.len() - 2].contains(['*', '$', '?', '#', '/'])
        );
    }
}
