//! caricshop's gRPC protocol, package `caricshop.v1`
//! (`proto/caricshop/v1/caricshop.proto`): the messages, the `Caric` and
//! `Monitor` clients and servers, and the file descriptor set that server
//! reflection serves; `connect`, how a client reaches a daemon.

pub mod v1 {
    tonic::include_proto!("caricshop.v1");

    /// The encoded `FileDescriptorSet` of the protocol, for
    /// tonic-reflection.
    pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("caricshop_descriptor");
}

pub mod connect;
