//! The participant's dispose that Fast DDS reads, sent once more after rustdds has sent its own.
//!
//! rustdds 0.15.1 disposes every endpoint and the participant when the `DomainParticipant` is
//! dropped, but without `PID_KEY_HASH`, which Fast DDS needs: its peers would keep the node's
//! topics until the 50 s lease runs out (docs/upstream-rustdds-dispose.md). Disposing the
//! participant removes every endpoint of it at the peer too, so one SPDP `DATA(p[UD])` that
//! carries the key hash ([`wire`]) is enough. It goes where rustdds sends SPDP: the multicast
//! group on every multicast-capable IPv4 interface (looped back, for peers on this host), and by
//! unicast to the well-known metatraffic port of each participant id below
//! [`wire::PARTICIPANT_SLOTS`] on every local IPv4 address (`127.0.0.1` included: the loopback
//! interface has no multicast). rustdds does not expose the locators of the participants it
//! discovered (`ParticipantDescription` has none), so peers on other hosts are reached by
//! multicast only.
//!
//! A destination that cannot be reached is an [`Error::Dispose`] for the caller to log: the node
//! has stopped by then, and peers still forget it when the lease runs out.

pub mod wire;

use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};

use ros2_client::Context;
use rustdds::RTPSEntity;
use socket2::{Domain, Protocol, Socket, Type};

use super::Error;

/// What the dispose needs of the participant, read while it exists (holding the participant
/// itself would keep it alive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Participant {
    pub prefix: [u8; 12],
    pub domain: u16,
    pub id: u16,
}

impl Participant {
    /// The participant of `context`.
    pub fn of(context: &Context) -> Self {
        let dp = context.domain_participant();
        let guid = dp.guid().to_bytes();
        let mut prefix = [0; 12];
        prefix.copy_from_slice(&guid[..12]);
        Participant {
            prefix,
            domain: dp.domain_id(),
            id: dp.participant_id(),
        }
    }

    /// The unicast destinations on a host with addresses `local`: every participant id but
    /// this one's.
    fn unicast(&self, local: &[Ipv4Addr]) -> Vec<SocketAddrV4> {
        let ports = (0..wire::PARTICIPANT_SLOTS)
            .filter(|pid| *pid != self.id)
            .map(|pid| wire::spdp_unicast_port(self.domain, pid));
        ports
            .flat_map(|port| local.iter().map(move |ip| SocketAddrV4::new(*ip, port)))
            .collect()
    }
}

/// Sends the dispose of `participant` (already dropped) to every destination; the errors, one
/// per destination that failed.
pub fn send(participant: &Participant) -> Vec<Error> {
    let message = wire::participant_dispose(participant.prefix);
    let (local, multicast) = local_ipv4();
    let group = SocketAddrV4::new(
        wire::SPDP_MULTICAST_GROUP,
        wire::spdp_multicast_port(participant.domain),
    );
    let mut errors: Vec<Error> = multicast
        .into_iter()
        .filter_map(|interface| {
            let source = send_multicast(&message, interface, group).err()?;
            let to = format!("{group} on {interface}");
            Some(Error::Dispose { to, source })
        })
        .collect();
    errors.extend(send_unicast(&message, &participant.unicast(&local)));
    errors
}

/// Sends `message` to each of `to` from one socket; the errors, one per destination.
fn send_unicast(message: &[u8], to: &[SocketAddrV4]) -> Vec<Error> {
    let socket = match UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0)) {
        Ok(socket) => socket,
        Err(source) => {
            let to = "a UDP socket to send from".to_string();
            return vec![Error::Dispose { to, source }];
        }
    };
    to.iter()
        .filter_map(|to| {
            let source = socket.send_to(message, to).err()?;
            let to = to.to_string();
            Some(Error::Dispose { to, source })
        })
        .collect()
}

fn send_multicast(message: &[u8], interface: Ipv4Addr, group: SocketAddrV4) -> std::io::Result<()> {
    let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
    socket.set_multicast_if_v4(&interface)?;
    socket.set_multicast_loop_v4(true)?;
    socket.send_to(message, &group.into()).map(|_| ())
}

/// Every local IPv4 address of an interface that is up, and those of them on a
/// multicast-capable interface.
fn local_ipv4() -> (Vec<Ipv4Addr>, Vec<Ipv4Addr>) {
    let (mut all, mut multicast) = (Vec::new(), Vec::new());
    for iface in netdev::get_interfaces().into_iter().filter(|i| i.is_up()) {
        for net in &iface.ipv4 {
            all.push(net.addr());
            if iface.is_multicast() {
                multicast.push(net.addr());
            }
        }
    }
    (all, multicast)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unicast_reaches_every_other_participant_id_on_every_local_address() {
        let p = Participant {
            prefix: [0; 12],
            domain: 1,
            id: 2,
        };
        let local = [Ipv4Addr::LOCALHOST, Ipv4Addr::new(192, 0, 2, 2)];
        let to = p.unicast(&local);
        assert_eq!(to.len(), 2 * (wire::PARTICIPANT_SLOTS as usize - 1));
        // Domain 1: 7650 + 10 + 2 pid; pid 2 (this participant's) is left out.
        assert!(to.contains(&SocketAddrV4::new(Ipv4Addr::LOCALHOST, 7660)));
        assert!(to.contains(&SocketAddrV4::new(Ipv4Addr::new(192, 0, 2, 2), 7662)));
        assert!(!to.iter().any(|a| a.port() == 7664));
        assert!(to.contains(&SocketAddrV4::new(Ipv4Addr::LOCALHOST, 7660 + 2 * 31)));
    }

    #[test]
    fn unicast_sends_the_message_to_each_destination_and_names_those_that_fail() {
        let listener = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).unwrap();
        listener
            .set_read_timeout(Some(std::time::Duration::from_secs(5)))
            .unwrap();
        let std::net::SocketAddr::V4(here) = listener.local_addr().unwrap() else {
            unreachable!("bound to an IPv4 address")
        };
        let message = wire::participant_dispose([9; 12]);
        // Port 0 is no destination (EINVAL): an error naming it, and the next one still sent.
        let nowhere = SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0);
        let errors = send_unicast(&message, &[nowhere, here]);
        let mut buf = [0; 128];
        let (n, _) = listener.recv_from(&mut buf).unwrap();
        assert_eq!(&buf[..n], &message[..]);
        let texts: Vec<String> = errors.iter().map(ToString::to_string).collect();
        assert_eq!(texts.len(), 1, "{texts:?}");
        assert!(
            texts[0].starts_with("sending the participant's dispose to 127.0.0.1:0: "),
            "{texts:?}"
        );
    }
}
